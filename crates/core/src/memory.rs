//! Fallible allocation of the buffers whose size a user chooses: the
//! volume's bricks and their §5 structures (octree ranges, cell
//! invisibility bits), the image, the entry-point buffer and the §4 ray
//! lists.
//!
//! `vec![x; n]` and `Vec::push` abort the whole process when the memory
//! cannot be had (`memory allocation of … bytes failed`, SIGABRT): a viewer
//! serving several tabs, or a Python session, would die with every
//! unsaved thing in it. These functions return [`OutOfMemory`] instead,
//! naming the buffer and its size, and every front end reports it as a
//! one-line error (issue 14, item 5).
//!
//! Zero-filled buffers come from `alloc_zeroed` (bytemuck's
//! `try_zeroed_vec`): the allocator hands out fresh zero pages, and the
//! kernel commits them only when they are written, so bricking a volume
//! that moves out of its linear copy slab by slab
//! ([`crate::volume::BrickedLayout::from_volume`]) still peaks at about one
//! volume.

/// A buffer could not be allocated.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("out of memory: {what} needs {} MiB", bytes.div_ceil(1 << 20))]
pub struct OutOfMemory {
    /// What the buffer is for ("the 512x512x1024 volume's bricks").
    pub what: String,
    pub bytes: usize,
}

impl OutOfMemory {
    pub(crate) fn new<T>(n: usize, what: impl FnOnce() -> String) -> Self {
        OutOfMemory {
            what: what(),
            bytes: n.saturating_mul(std::mem::size_of::<T>()),
        }
    }
}

/// `n` zero values (zero pages, committed when written), or [`OutOfMemory`]
/// naming `what`.
pub(crate) fn zeroed<T: bytemuck::Zeroable>(n: usize, what: impl FnOnce() -> String) -> Result<Vec<T>, OutOfMemory> {
    bytemuck::allocation::try_zeroed_vec(n).map_err(|()| OutOfMemory::new::<T>(n, what))
}

/// `n` copies of `value`, or [`OutOfMemory`] naming `what`.
pub(crate) fn filled<T: Clone>(n: usize, value: T, what: impl FnOnce() -> String) -> Result<Vec<T>, OutOfMemory> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| OutOfMemory::new::<T>(n, what))?;
    v.resize(n, value);
    Ok(v)
}

/// Makes room for one more element in `v` (doubling, as `push` would), or
/// `false` when the memory cannot be had.
#[inline(always)]
pub(crate) fn try_grow<T>(v: &mut Vec<T>) -> bool {
    v.len() < v.capacity() || v.try_reserve(v.len().max(4)).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_allocation_larger_than_the_address_space_is_an_error_naming_it() {
        let e = zeroed::<u16>(usize::MAX / 2, || "the test's bricks".into()).unwrap_err();
        assert_eq!(e.what, "the test's bricks");
        assert!(e.to_string().starts_with("out of memory: the test's bricks needs "), "{e}");
        let e = filled(usize::MAX / 8, [0u16, 1], || "ranges".into()).unwrap_err();
        assert_eq!(e.bytes, usize::MAX / 8 * 4);
    }

    #[test]
    fn zeroed_and_filled_buffers_hold_what_was_asked() {
        assert_eq!(zeroed::<u64>(5, String::new).unwrap(), vec![0; 5]);
        assert_eq!(zeroed::<f32>(0, String::new).unwrap(), Vec::<f32>::new());
        assert_eq!(filled(3, [7u16, 1], String::new).unwrap(), vec![[7, 1]; 3]);
        let mut v: Vec<u8> = Vec::new();
        for i in 0..100 {
            assert!(try_grow(&mut v));
            v.push(i);
        }
        assert_eq!(v.len(), 100);
    }
}
