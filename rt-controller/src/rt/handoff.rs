//! Lock-free, allocation-free hand-over between the real-time control thread
//! and the non-real-time threads, built on `rtrb` single-producer
//! single-consumer rings.
//!
//! * [`telemetry_channel`]: RT -> non-RT (state samples, events). The RT
//!   side's [`TelemetrySender::try_send`] never blocks: when the ring is full
//!   the sample is dropped and counted, because a slow logger must never
//!   delay a torque command.
//! * [`mailbox_with`]: hands over large preallocated buffers (`Box<T>`) by
//!   ownership, for data too big to copy through a ring every cycle.
//!
//! The orders to the control thread carry setpoint buffers, so they go
//! through an `rtrb` ring of their own (`crate::control_thread`), whose
//! buffers come back to the supervisor instead of being freed.
//!
//! Why `T: Copy` for the channel: a `Copy` type has no destructor, so a
//! value left in a ring, or overwritten while draining to the newest, is never
//! freed on the RT thread. Types that own heap memory go through the mailbox,
//! which returns every buffer to the non-RT side instead of dropping it.
//!
//! All endpoints are `Send`: create them at start-up, move one end into the
//! RT thread. Creating them allocates the rings; using them does not. Dropping
//! the last end of a ring frees it, so drop RT-side ends after the loop.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rtrb::{Consumer, Producer, PushError, RingBuffer};

/// Creates an RT -> non-RT telemetry channel holding up to `capacity` values
/// (at least 1).
pub fn telemetry_channel<T: Copy + Send>(
    capacity: usize,
) -> (TelemetrySender<T>, TelemetryReceiver<T>) {
    let (producer, consumer) = RingBuffer::new(capacity.max(1));
    let dropped = Arc::new(AtomicU64::new(0));
    (
        TelemetrySender {
            producer,
            dropped: Arc::clone(&dropped),
        },
        TelemetryReceiver { consumer, dropped },
    )
}

/// RT end of a telemetry channel.
#[derive(Debug)]
pub struct TelemetrySender<T> {
    producer: Producer<T>,
    /// Shared so the non-RT side can report drops; a relaxed atomic add is
    /// wait-free and allocation-free.
    dropped: Arc<AtomicU64>,
}

impl<T: Copy + Send> TelemetrySender<T> {
    /// Sends `value` if there is room; otherwise drops it and counts the drop.
    /// Returns whether it was sent. Never blocks or allocates.
    pub fn try_send(&mut self, value: T) -> bool {
        match self.producer.push(value) {
            Ok(()) => true,
            Err(PushError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Values dropped so far because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// True once the receiving end has been dropped.
    pub fn is_receiver_gone(&self) -> bool {
        self.producer.is_abandoned()
    }
}

/// Non-RT end of a telemetry channel.
#[derive(Debug)]
pub struct TelemetryReceiver<T> {
    consumer: Consumer<T>,
    dropped: Arc<AtomicU64>,
}

impl<T: Copy + Send> TelemetryReceiver<T> {
    /// The oldest queued value, if any.
    pub fn try_recv(&mut self) -> Option<T> {
        self.consumer.pop().ok()
    }

    /// Iterates over everything queued right now (oldest first).
    pub fn drain(&mut self) -> impl Iterator<Item = T> + '_ {
        std::iter::from_fn(move || self.consumer.pop().ok())
    }

    /// Drains and returns only the newest value.
    pub fn latest(&mut self) -> Option<T> {
        self.drain().last()
    }

    /// Values the RT side dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// True once the RT side has dropped its end.
    pub fn is_sender_gone(&self) -> bool {
        self.consumer.is_abandoned()
    }
}

/// Source of mailbox identities, so a buffer cannot be posted to a mailbox
/// it does not belong to (which would break the capacity argument below).
static NEXT_MAILBOX_ID: AtomicU64 = AtomicU64::new(1);

/// A preallocated buffer circulating in one mailbox. Only the mailbox
/// creates them, so the number in circulation is fixed.
#[derive(Debug)]
pub struct MailboxBuffer<T> {
    data: Box<T>,
    mailbox: u64,
}

impl<T> std::ops::Deref for MailboxBuffer<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.data
    }
}

impl<T> std::ops::DerefMut for MailboxBuffer<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.data
    }
}

/// Creates a mailbox with `buffers` preallocated buffers made by `make`
/// (allocates; call at start-up). Three buffers let the writer fill one while
/// one waits and the reader uses a third; with fewer the writer may have to
/// wait for the reader.
///
/// # Design
/// Two rings carry `MailboxBuffer`s by ownership: "full" (writer -> reader)
/// and "empty" (reader -> writer). Nothing is copied, so a 10 000-setpoint
/// trajectory changes hands in O(1), and nothing is allocated or freed after
/// creation: the reader returns a buffer it is done with instead of dropping
/// it, so the RT thread never calls the allocator. Either end may be the RT
/// thread: the trajectory mailbox has the RT thread as reader, the latency
/// interval hand-over ([`crate::rt::latency::latency_intervals`]) as writer.
///
/// Each ring's capacity equals the number of buffers, and every buffer is in
/// exactly one place (an end's hands, a ring, the reader's current slot), so
/// a push always finds room: neither end ever has to block, drop or free.
pub fn mailbox_with<T: Send>(
    buffers: usize,
    mut make: impl FnMut() -> Box<T>,
) -> (MailboxWriter<T>, MailboxReader<T>) {
    let id = NEXT_MAILBOX_ID.fetch_add(1, Ordering::Relaxed);
    let cap = buffers.max(1);
    let (full_tx, full_rx) = RingBuffer::new(cap);
    let (mut empty_tx, empty_rx) = RingBuffer::new(cap);
    for _ in 0..buffers {
        let buf = MailboxBuffer {
            data: make(),
            mailbox: id,
        };
        // Cannot fail: `buffers` pushes into a ring of capacity `buffers`.
        if empty_tx.push(buf).is_err() {
            unreachable!("mailbox ring sized to the buffer count");
        }
    }
    (
        MailboxWriter {
            full: full_tx,
            empty: empty_rx,
            id,
            buffers,
        },
        MailboxReader {
            full: full_rx,
            empty: empty_tx,
            current: None,
            id,
        },
    )
}

/// The filling end of a mailbox.
#[derive(Debug)]
pub struct MailboxWriter<T> {
    full: Producer<MailboxBuffer<T>>,
    empty: Consumer<MailboxBuffer<T>>,
    id: u64,
    buffers: usize,
}

impl<T: Send> MailboxWriter<T> {
    /// An empty buffer to fill, if one has come back. Never blocks or
    /// allocates. The buffer holds whatever it held last: overwrite it.
    pub fn acquire(&mut self) -> Option<MailboxBuffer<T>> {
        self.empty.pop().ok()
    }

    /// Polls [`Self::acquire`] until a buffer comes back or `timeout` passes,
    /// sleeping 100 µs between polls. Non-RT side only (it sleeps).
    pub fn acquire_timeout(&mut self, timeout: Duration) -> Option<MailboxBuffer<T>> {
        let start = Instant::now();
        loop {
            if let Some(b) = self.acquire() {
                return Some(b);
            }
            if start.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(Duration::from_micros(100));
        }
    }

    /// Posts a filled buffer to the reader. Never blocks or allocates.
    /// `Err(buffer)` only if the buffer belongs to another mailbox.
    pub fn publish(&mut self, buffer: MailboxBuffer<T>) -> Result<(), MailboxBuffer<T>> {
        if buffer.mailbox != self.id {
            return Err(buffer);
        }
        // Room is guaranteed (see `mailbox_with`); map the impossible case
        // to handing the buffer back rather than dropping (freeing) it.
        self.full.push(buffer).map_err(|PushError::Full(b)| b)
    }

    /// Buffers in this mailbox.
    pub fn buffers(&self) -> usize {
        self.buffers
    }

    /// True once the reader has been dropped.
    pub fn is_reader_gone(&self) -> bool {
        self.full.is_abandoned()
    }
}

/// The consuming end of a mailbox.
///
/// Two ways to use it: [`Self::refresh`] + [`Self::current`] keep the newest
/// buffer as the current one and return superseded buffers automatically
/// (trajectories); [`Self::take`] + [`Self::release`] process every buffer in
/// order (latency intervals).
#[derive(Debug)]
pub struct MailboxReader<T> {
    full: Consumer<MailboxBuffer<T>>,
    empty: Producer<MailboxBuffer<T>>,
    current: Option<MailboxBuffer<T>>,
    id: u64,
}

impl<T: Send> MailboxReader<T> {
    /// Adopts the newest posted buffer as current, returning the previous
    /// current buffer and any skipped ones to the writer. True when the
    /// current buffer changed. Never blocks, allocates or frees.
    pub fn refresh(&mut self) -> bool {
        let mut changed = false;
        while let Ok(newer) = self.full.pop() {
            changed = true;
            if let Some(old) = self.current.replace(newer) {
                self.give_back(old);
            }
        }
        changed
    }

    /// The current buffer (None until the first post has been adopted).
    pub fn current(&self) -> Option<&T> {
        self.current.as_deref()
    }

    /// The current buffer, mutably (e.g. to mark progress in it).
    pub fn current_mut(&mut self) -> Option<&mut T> {
        self.current.as_deref_mut()
    }

    /// The oldest posted buffer, by ownership. Give it back with
    /// [`Self::release`]; do not drop it on the RT thread (that frees it).
    pub fn take(&mut self) -> Option<MailboxBuffer<T>> {
        self.full.pop().ok()
    }

    /// Returns a buffer to the writer. `Err(buffer)` only if it belongs to
    /// another mailbox.
    pub fn release(&mut self, buffer: MailboxBuffer<T>) -> Result<(), MailboxBuffer<T>> {
        if buffer.mailbox != self.id {
            return Err(buffer);
        }
        self.empty.push(buffer).map_err(|PushError::Full(b)| b)
    }

    /// True once the writer has been dropped.
    pub fn is_writer_gone(&self) -> bool {
        self.full.is_abandoned()
    }

    fn give_back(&mut self, buffer: MailboxBuffer<T>) {
        if let Err(PushError::Full(b)) = self.empty.push(buffer) {
            // Unreachable by the capacity argument in `mailbox_with`. Leak
            // rather than free, so even a broken invariant cannot make the RT
            // thread call the allocator.
            debug_assert!(false, "mailbox return ring full");
            std::mem::forget(b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foreign_buffer_is_refused() {
        let (mut wa, _ra) = mailbox_with(1, || Box::new(0u32));
        let (mut wb, _rb) = mailbox_with(1, || Box::new(0u32));
        let b = wb.acquire().expect("one buffer");
        let b = wa.publish(b).expect_err("foreign buffer refused");
        wb.publish(b).expect("own buffer accepted");
    }
}
