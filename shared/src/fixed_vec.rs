//! A bounded vector with a guaranteed `#[repr(C)]` layout, for shared memory.
//!
//! Hand-written rather than `heapless::Vec` because messages cross process
//! boundaries through iceoryx2: `heapless::Vec` gives no `#[repr(C)]` layout
//! guarantee (its field order and length type may change between releases,
//! and two binaries built against different versions would disagree) and it
//! does not implement `ZeroCopySend`. `FixedVec` is `{ len: u32, items: [T; N] }`
//! and nothing else.
//!
//! The length field lives in memory another process writes, so it is never
//! trusted: every read clamps it to `N`, and [`FixedVec::raw_len`] exposes the
//! stored value so message validation can reject it. Serde writes only the
//! live items (as a sequence) and deserialisation refuses more than `N`.

use core::fmt;
use core::marker::PhantomData;

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::de::{Deserialize, Deserializer, Error as _, SeqAccess, Visitor};
use serde::ser::{Serialize, SerializeSeq, Serializer};

/// The vector is full, or a slice does not fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("fixed vector capacity {capacity} exceeded")]
pub struct CapacityError {
    /// Capacity of the vector that refused the items.
    pub capacity: usize,
}

/// A vector of at most `N` `Copy` items stored inline, with a C layout.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct FixedVec<T: Copy + Default, const N: usize> {
    /// Number of live items. Only ever written as `<= N` by this code, but
    /// read as untrusted (another process may have written it).
    len: u32,
    /// Storage; items at `len..` are kept at `T::default()` by this code.
    items: [T; N],
}

// SAFETY: `FixedVec` is `#[repr(C)]`, holds only a `u32` and an inline array
// of `T` (no pointers, references or handles), and `T: ZeroCopySend` makes
// every item self-contained as well, so the whole value is meaningful in any
// process's address space. A corrupt `len` cannot cause out-of-bounds access
// because every read clamps it to `N`.
unsafe impl<T: Copy + Default + ZeroCopySend, const N: usize> ZeroCopySend for FixedVec<T, N> {}

impl<T: Copy + Default, const N: usize> FixedVec<T, N> {
    /// Maximum number of items.
    pub const CAPACITY: usize = {
        // `len` is a u32 on the wire and in memory.
        assert!(N <= u32::MAX as usize, "FixedVec capacity must fit in u32");
        N
    };

    /// An empty vector.
    pub fn new() -> Self {
        Self {
            len: 0,
            items: [T::default(); N],
        }
    }

    /// A vector holding a copy of `items`, or an error if there are more than `N`.
    pub fn from_slice(items: &[T]) -> Result<Self, CapacityError> {
        if items.len() > Self::CAPACITY {
            return Err(CapacityError { capacity: N });
        }
        let mut v = Self::new();
        v.items[..items.len()].copy_from_slice(items);
        // Fits: checked against CAPACITY, which fits in u32.
        v.len = items.len() as u32;
        Ok(v)
    }

    /// Appends `item`, or returns an error (leaving the vector unchanged) when full.
    ///
    /// The item is not handed back on error because `T: Copy`.
    pub fn push(&mut self, item: T) -> Result<(), CapacityError> {
        let len = self.len();
        if len >= Self::CAPACITY {
            return Err(CapacityError { capacity: N });
        }
        self.items[len] = item;
        self.len = (len + 1) as u32;
        Ok(())
    }

    /// Number of live items, clamped to `N` whatever the stored field says.
    pub fn len(&self) -> usize {
        (self.len as usize).min(N)
    }

    /// The stored length field, unclamped. Differs from [`len`](Self::len)
    /// only when the memory was written by something other than this type's
    /// methods (a corrupt or hostile peer); validation uses it to reject that.
    pub fn raw_len(&self) -> u32 {
        self.len
    }

    /// True when there are no live items.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True when another [`push`](Self::push) would fail.
    pub fn is_full(&self) -> bool {
        self.len() >= N
    }

    /// Removes every item (resetting storage so stale data never leaks).
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    /// The live items.
    pub fn as_slice(&self) -> &[T] {
        &self.items[..self.len()]
    }

    /// The live items, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        let len = self.len();
        &mut self.items[..len]
    }

    /// Iterator over the live items.
    pub fn iter(&self) -> core::slice::Iter<'_, T> {
        self.as_slice().iter()
    }
}

impl<T: Copy + Default, const N: usize> Default for FixedVec<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

/// Equality of the live items only; the unused storage tail is irrelevant.
impl<T: Copy + Default + PartialEq, const N: usize> PartialEq for FixedVec<T, N> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<T: Copy + Default + Eq, const N: usize> Eq for FixedVec<T, N> {}

/// Prints the live items only, like a slice (the full array would drown logs).
impl<T: Copy + Default + fmt::Debug, const N: usize> fmt::Debug for FixedVec<T, N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<'a, T: Copy + Default, const N: usize> IntoIterator for &'a FixedVec<T, N> {
    type Item = &'a T;
    type IntoIter = core::slice::Iter<'a, T>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T: Copy + Default, const N: usize> TryFrom<&[T]> for FixedVec<T, N> {
    type Error = CapacityError;

    fn try_from(items: &[T]) -> Result<Self, Self::Error> {
        Self::from_slice(items)
    }
}

impl<T: Copy + Default + Serialize, const N: usize> Serialize for FixedVec<T, N> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let items = self.as_slice();
        let mut seq = serializer.serialize_seq(Some(items.len()))?;
        for item in items {
            seq.serialize_element(item)?;
        }
        seq.end()
    }
}

impl<'de, T: Copy + Default + Deserialize<'de>, const N: usize> Deserialize<'de>
    for FixedVec<T, N>
{
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct FixedVecVisitor<T, const N: usize>(PhantomData<T>);

        impl<'de, T: Copy + Default + Deserialize<'de>, const N: usize> Visitor<'de>
            for FixedVecVisitor<T, N>
        {
            type Value = FixedVec<T, N>;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "a sequence of at most {N} items")
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                // Reject an announced oversize length before reading anything:
                // cheap, and a corrupt length prefix fails fast.
                if let Some(hint) = seq.size_hint()
                    && hint > N
                {
                    return Err(A::Error::invalid_length(hint, &self));
                }
                let mut v = FixedVec::<T, N>::new();
                while let Some(item) = seq.next_element::<T>()? {
                    if v.push(item).is_err() {
                        // Count what we saw so far, plus this one.
                        return Err(A::Error::invalid_length(N + 1, &self));
                    }
                }
                Ok(v)
            }
        }

        deserializer.deserialize_seq(FixedVecVisitor::<T, N>(PhantomData))
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::format;

    type V = FixedVec<u16, 3>;

    #[test]
    fn push_until_full() {
        let mut v = V::new();
        assert!(v.is_empty());
        for i in 0..3 {
            v.push(i).expect("room left");
        }
        assert!(v.is_full());
        assert_eq!(v.push(9), Err(CapacityError { capacity: 3 }));
        assert_eq!(v.as_slice(), &[0, 1, 2]);
        assert_eq!(v.len(), 3);
        assert_eq!(v.iter().copied().sum::<u16>(), 3);
        v.clear();
        assert!(v.is_empty());
        assert_eq!(v.as_slice(), &[] as &[u16]);
    }

    #[test]
    fn from_slice_bounds() {
        assert_eq!(V::from_slice(&[1, 2]).map(|v| v.len()), Ok(2));
        assert_eq!(V::from_slice(&[1, 2, 3]).map(|v| v.len()), Ok(3));
        assert!(V::from_slice(&[1, 2, 3, 4]).is_err());
        assert!(V::try_from(&[1u16, 2, 3, 4][..]).is_err());
    }

    #[test]
    fn equality_ignores_dead_storage() {
        let mut a = V::from_slice(&[1, 2, 3]).expect("fits");
        a.len = 1; // simulate a shorter live prefix over stale storage
        let b = V::from_slice(&[1]).expect("fits");
        assert_eq!(a, b);
        assert_ne!(a, V::from_slice(&[2]).expect("fits"));
    }

    #[test]
    fn corrupt_len_is_clamped() {
        let mut v = V::from_slice(&[4, 5]).expect("fits");
        v.len = u32::MAX; // as if another process wrote garbage
        assert_eq!(v.len(), 3);
        assert_eq!(v.raw_len(), u32::MAX);
        assert_eq!(v.as_slice(), &[4, 5, 0]);
        assert!(v.push(1).is_err());
        assert_eq!(format!("{v:?}"), "[4, 5, 0]");
    }

    #[test]
    fn postcard_writes_live_items_only() {
        let v = V::from_slice(&[7, 8]).expect("fits");
        let mut buf = [0u8; 16];
        let bytes = postcard::to_slice(&v, &mut buf).expect("fits");
        assert_eq!(bytes, &[2, 7, 8]); // varint length, then varint items
        let back: V = postcard::from_bytes(bytes).expect("valid");
        assert_eq!(back, v);
    }

    #[test]
    fn postcard_rejects_too_many_items() {
        // Length prefix 4 > N = 3, followed by four valid items.
        assert!(postcard::from_bytes::<V>(&[4, 1, 2, 3, 4]).is_err());
        // Huge length prefix with no data must not allocate or panic.
        assert!(postcard::from_bytes::<V>(&[0xff, 0xff, 0xff, 0xff, 0x0f]).is_err());
    }

    #[test]
    fn json_rejects_too_many_items_without_size_hint() {
        // serde_json gives no size hint, exercising the counting path.
        let v: V = serde_json::from_str("[1,2,3]").expect("fits");
        assert_eq!(v.as_slice(), &[1, 2, 3]);
        let err = serde_json::from_str::<V>("[1,2,3,4]");
        assert!(err.is_err());
        assert_eq!(serde_json::to_string(&v).expect("serialises"), "[1,2,3]");
    }

    #[test]
    fn layout_is_len_then_items() {
        assert_eq!(core::mem::size_of::<FixedVec<u32, 5>>(), 4 + 5 * 4);
        assert_eq!(core::mem::size_of::<FixedVec<[f32; 2], 48>>(), 4 + 48 * 8);
        assert_eq!(core::mem::offset_of!(FixedVec<u32, 5>, items), 4);
    }
}
