//! What the benchmark asks of the operating system: socket buffers, the
//! CPUs it may run on and pinning to one, the load average.

/// A read timed out (no message within the socket's timeout).
pub(super) fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

/// Asks for `bytes` of socket buffer (`SO_RCVBUFFORCE`/`SO_SNDBUFFORCE` as
/// root, else the capped `SO_RCVBUF`/`SO_SNDBUF`); returns what the kernel
/// reports it gave.
pub(super) fn set_socket_buffer(fd: i32, receive: bool, bytes: usize) -> usize {
    let (force, plain) = if receive {
        (libc::SO_RCVBUFFORCE, libc::SO_RCVBUF)
    } else {
        (libc::SO_SNDBUFFORCE, libc::SO_SNDBUF)
    };
    let v = bytes.min(i32::MAX as usize) as libc::c_int;
    let size = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: `fd` is an open socket owned by the caller; `v` lives across
    // the calls and `size` is its size.
    unsafe {
        let p = (&v as *const libc::c_int).cast();
        if libc::setsockopt(fd, libc::SOL_SOCKET, force, p, size) != 0 {
            let _ = libc::setsockopt(fd, libc::SOL_SOCKET, plain, p, size);
        }
        let mut got: libc::c_int = 0;
        let mut len = size;
        if libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            plain,
            (&mut got as *mut libc::c_int).cast(),
            &mut len,
        ) == 0
        {
            got.max(0) as usize
        } else {
            0
        }
    }
}

/// /proc/loadavg's three load averages, if readable.
pub(crate) fn load_average() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut it = s.split_whitespace().map(|w| w.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

/// The CPUs this process may run on.
pub(super) fn allowed_cpus() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data (all-zero is the empty set);
    // sched_getaffinity only writes into it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let size = std::mem::size_of::<libc::cpu_set_t>();
    if unsafe { libc::sched_getaffinity(0, size, &mut set) } != 0 {
        return Vec::new();
    }
    (0..libc::CPU_SETSIZE as usize)
        // SAFETY: the index is below CPU_SETSIZE.
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect()
}

/// Pins the calling thread to `cpu`; false if the kernel refused.
pub(super) fn pin_to(cpu: usize) -> bool {
    if cpu >= libc::CPU_SETSIZE as usize {
        return false;
    }
    // SAFETY: as above; CPU_SET with an index below CPU_SETSIZE, and
    // sched_setaffinity only reads the set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

/// Where the two ends run: sender and receiver on two different CPUs, as
/// the processes of the product are (otherwise, whenever the sender's timer
/// fires on the receiver's CPU, the "latency" is a context switch back and
/// forth).
pub(super) struct Pinning {
    /// CPUs available before the pinning narrowed this thread's set.
    pub(super) cpus: usize,
    pub(super) receiver_cpu: Option<usize>,
    pub(super) sender_cpu: Option<usize>,
}

impl Pinning {
    /// Pins this thread (the receiver) to the last allowed CPU and picks
    /// the one before it for the sender.
    pub(super) fn choose() -> Self {
        let cpus = allowed_cpus();
        let (receiver_cpu, sender_cpu) = match cpus.as_slice() {
            [.., a, b] if pin_to(*b) => (Some(*b), Some(*a)),
            _ => (None, None),
        };
        Self {
            cpus: cpus.len().max(1),
            receiver_cpu,
            sender_cpu,
        }
    }
}
