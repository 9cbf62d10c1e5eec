//! Fresh output memory faulted in with one system call instead of one page fault per page.
//!
//! A large new array (a few MB: a minute of samples) usually comes from a fresh anonymous
//! mapping, whose pages the kernel maps only when first written: one fault per 4 KiB page,
//! which at W = 51 costs about as long as the filter itself. When any page of the output is
//! not yet resident, `MADV_POPULATE_WRITE` (Linux 5.14) maps the whole range in one call, in
//! batches, before the kernel writes to it. Memory that is already resident (a heap block
//! reused from an earlier call) is left alone: populating it again only walks its page tables.
//! Where the call is missing (older kernels, other systems) nothing changes: the pages fault
//! in on first write, as they always did.
//!
//! An output of 1 MiB or more gets a mapping of its own instead ([`Output`]), aligned to
//! 2 MiB and advised `MADV_HUGEPAGE`, so that where transparent huge pages are enabled
//! ("madvise" or "always") the kernel maps it 2 MiB at a time. On the development machine (a
//! shared VM; an ad-hoc measurement, median of 31 mappings of 4 MiB, not one of the benches)
//! populating cost 4.0 ns per float64 in 4 KiB pages and 0.15 ns in huge pages, against
//! about 2 ns per sample for the W = 51 filter. When numpy frees the array, its mapping is
//! kept for the next output of the same size (at most four, 64 MiB in all), as an allocator
//! keeps a freed block: a caller filtering arrays of one length in a loop then maps once.

use numpy::{IntoPyArray, PyArray1, ndarray::ArrayView1};
use pyo3::prelude::*;

/// Outputs smaller than this are left to fault in page by page (a few faults cost less than
/// the two system calls).
const MIN_BYTES: usize = 256 * 1024;

/// Faults in the pages wholly inside `len` bytes from `ptr` when any of them is not
/// resident yet. Writes nothing: the caller's memory keeps its contents.
#[cfg(target_os = "linux")]
fn populate(ptr: *mut u8, len: usize) {
    if len < MIN_BYTES {
        return;
    }
    // SAFETY (whole function): `sysconf` reads a constant; `mincore` reads the page tables of
    // the caller's own allocation into a local array; `madvise(MADV_POPULATE_WRITE)` on pages
    // of that allocation maps them without changing their contents. Each call's failure
    // (ENOMEM, EINVAL on a kernel without the advice) only leaves the pages to fault in.
    #[allow(unsafe_code)]
    unsafe {
        let page = match libc::sysconf(libc::_SC_PAGESIZE) {
            p if p > 0 => p as usize,
            _ => return,
        };
        let start = (ptr as usize).div_ceil(page) * page;
        let end = (ptr as usize + len) / page * page;
        if end <= start {
            return;
        }
        if !any_missing(start, end, page) {
            return;
        }
        let _ = libc::madvise(
            start as *mut libc::c_void,
            end - start,
            libc::MADV_POPULATE_WRITE,
        );
    }
}

/// Whether any page of `[start, end)` (page-aligned) is not resident; false when the kernel
/// cannot tell (then nothing is populated).
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
unsafe fn any_missing(start: usize, end: usize, page: usize) -> bool {
    const CHUNK_PAGES: usize = 1024;
    let mut residency = [0u8; CHUNK_PAGES];
    let mut at = start;
    while at < end {
        let pages = ((end - at) / page).min(CHUNK_PAGES);
        // SAFETY: see `populate`; `residency` holds `pages` bytes.
        let rc = unsafe {
            libc::mincore(
                at as *mut libc::c_void,
                pages * page,
                residency.as_mut_ptr().cast(),
            )
        };
        if rc != 0 {
            return false;
        }
        if residency[..pages].iter().any(|&r| r & 1 == 0) {
            return true;
        }
        at += pages * page;
    }
    false
}

/// Elsewhere the pages fault in on first write.
#[cfg(not(target_os = "linux"))]
fn populate(_ptr: *mut u8, _len: usize) {}

/// [`populate`] on the memory of `v`, initialised or not (its contents are kept).
pub fn populate_slice<T>(v: &mut [T]) {
    populate(v.as_mut_ptr().cast(), std::mem::size_of_val(v));
}

/// [`populate_slice`] on the spare capacity of `v` that `additional` more values will fill
/// (reserved first).
pub fn populate_spare(v: &mut Vec<f64>, additional: usize) {
    v.reserve(additional);
    populate_slice(&mut v.spare_capacity_mut()[..additional]);
}

/// A new float64 output: a mapping of its own (huge pages where the kernel gives them) when
/// it is large, else a heap vector whose pages are faulted in by [`populate_slice`].
pub enum Output {
    /// Below [`Mapping::MIN_BYTES`], or when the mapping failed.
    Heap(Vec<f64>),
    /// A dedicated, 2 MiB-aligned anonymous mapping.
    Mapped(Mapping),
}

impl Output {
    /// `n` values, resident before the caller writes them: zeros, or (a reused mapping) the
    /// values an earlier output left, so the caller must write every one.
    pub fn new(n: usize) -> Self {
        match Mapping::new(n) {
            Some(m) => Output::Mapped(m),
            None => {
                let mut y = vec![0.0; n];
                populate_slice(&mut y);
                Output::Heap(y)
            }
        }
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        match self {
            Output::Heap(v) => v,
            Output::Mapped(m) => m.as_slice(),
        }
    }

    /// The values, to write.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        match self {
            Output::Heap(v) => v,
            Output::Mapped(m) => m.as_mut_slice(),
        }
    }

    /// A numpy array that owns the memory (no copy): a vector's through numpy's own
    /// container, a mapping's through a [`MappedOutput`] as the array's base, which gives
    /// the mapping back ([`recycle`]) when the array and its views are freed.
    pub fn into_pyarray(self, py: Python<'_>) -> PyResult<Bound<'_, PyArray1<f64>>> {
        match self {
            Output::Heap(v) => Ok(v.into_pyarray(py)),
            Output::Mapped(m) => {
                let (ptr, n) = (m.ptr(), m.len());
                let owner = Bound::new(py, MappedOutput(m))?;
                // SAFETY: `ptr` points at `n` initialised f64 owned by `owner`'s mapping,
                // which numpy keeps alive as the array's base for as long as the array (or
                // any view of it) exists; the mapping never moves, and nothing else
                // references its memory.
                #[allow(unsafe_code)]
                let array = unsafe {
                    let view = ArrayView1::from_shape_ptr(n, ptr);
                    PyArray1::borrow_from_array(&view, owner.into_any())
                };
                Ok(array)
            }
        }
    }
}

/// The owner of a mapped output array's memory (the array's ``base``): holding it keeps
/// the mapping alive; dropping it gives the mapping back ([`recycle`]).
#[pyclass(module = "tirefriction", name = "_MappedOutput", frozen)]
pub struct MappedOutput(#[allow(dead_code, reason = "held for its drop")] Mapping);

/// Mappings of freed outputs, kept for the next output of the same mapped size, as an
/// allocator keeps a freed block for the next request: a reused mapping is resident
/// already, so it costs no page faults at all (a caller filtering arrays of one length in a
/// loop, each into a new array, pays the mapping once). At most [`KEPT`] mappings and
/// [`KEPT_BYTES`] in all, the oldest unmapped first; larger ones are unmapped at once.
static FREED: std::sync::Mutex<Vec<Mapping>> = std::sync::Mutex::new(Vec::new());
/// See [`FREED`].
const KEPT: usize = 4;
/// See [`FREED`].
const KEPT_BYTES: usize = 64 << 20;

/// A mapping no longer used, into [`FREED`] (or unmapped).
fn recycle(m: Mapping) {
    if m.mapped > KEPT_BYTES {
        m.unmap();
        return;
    }
    let mut freed = FREED.lock().unwrap_or_else(|e| e.into_inner());
    freed.push(m);
    while freed.len() > KEPT || freed.iter().map(|m| m.mapped).sum::<usize>() > KEPT_BYTES {
        freed.remove(0).unmap();
    }
}

/// A freed mapping of exactly `mapped` bytes, if one is kept.
fn reuse(mapped: usize) -> Option<Mapping> {
    let mut freed = FREED.lock().unwrap_or_else(|e| e.into_inner());
    let at = freed.iter().rposition(|m| m.mapped == mapped)?;
    Some(freed.remove(at))
}

/// An anonymous mapping of `len` float64, aligned to 2 MiB, advised as huge pages and
/// populated; zero-filled when new, holding an earlier output's values when reused from
/// [`FREED`]; given back to [`FREED`] on drop ([`recycle`]).
pub struct Mapping {
    /// Start of the mapping (2 MiB-aligned).
    addr: usize,
    /// Bytes mapped (a multiple of the page size).
    mapped: usize,
    /// Values.
    len: usize,
}

impl Mapping {
    /// Smaller outputs stay on the heap: a huge page would be mostly waste, and the filter
    /// is short next to the mmap and munmap calls.
    pub const MIN_BYTES: usize = 1 << 20;
    /// The huge-page size that alignment and rounding assume (x86-64 and arm64 with 4 KiB
    /// pages; elsewhere the advice is just not taken).
    const HUGE: usize = 2 << 20;

    /// The mapping for `len` values; `None` below [`Self::MIN_BYTES`], off Linux, or when a
    /// system call fails (the caller then uses the heap).
    #[cfg(target_os = "linux")]
    pub fn new(len: usize) -> Option<Self> {
        let bytes = len.checked_mul(std::mem::size_of::<f64>())?;
        if bytes < Self::MIN_BYTES {
            return None;
        }
        // SAFETY (whole block): `sysconf` reads a constant; `mmap` of fresh anonymous memory
        // aliases nothing; the `munmap`s release only the parts of that mapping outside the
        // kept range; `madvise` on the kept range changes how it is backed, not its (zero)
        // contents. Any failure unmaps what was mapped and returns `None`.
        #[allow(unsafe_code)]
        unsafe {
            let page = match libc::sysconf(libc::_SC_PAGESIZE) {
                p if p > 0 => p as usize,
                _ => return None,
            };
            // Whole huge pages, and the last partial one as a huge page too when it is at
            // least half full (so at most a third of the mapping is padding); otherwise the
            // tail stays in small pages.
            let rem = bytes % Self::HUGE;
            let mapped = if rem == 0 || rem >= Self::HUGE / 2 {
                bytes.checked_next_multiple_of(Self::HUGE)?
            } else {
                bytes.checked_next_multiple_of(page)?
            };
            if let Some(mut m) = reuse(mapped) {
                m.len = len;
                return Some(m);
            }
            let reserve = mapped.checked_add(Self::HUGE)?;
            let raw = libc::mmap(
                std::ptr::null_mut(),
                reserve,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            );
            if raw == libc::MAP_FAILED {
                return None;
            }
            let raw = raw as usize;
            let addr = raw.next_multiple_of(Self::HUGE);
            let head = addr - raw;
            let tail = reserve - head - mapped;
            if head > 0 {
                libc::munmap(raw as *mut libc::c_void, head);
            }
            if tail > 0 {
                libc::munmap((addr + mapped) as *mut libc::c_void, tail);
            }
            // Either advice may be refused (THP off, an old kernel): the pages then come
            // 4 KiB at a time, populated here or on first write.
            let _ = libc::madvise(addr as *mut libc::c_void, mapped, libc::MADV_HUGEPAGE);
            let _ = libc::madvise(
                addr as *mut libc::c_void,
                bytes.next_multiple_of(page),
                libc::MADV_POPULATE_WRITE,
            );
            Some(Mapping { addr, mapped, len })
        }
    }

    /// Off Linux outputs stay on the heap.
    #[cfg(not(target_os = "linux"))]
    pub fn new(_len: usize) -> Option<Self> {
        None
    }

    fn ptr(&self) -> *mut f64 {
        self.addr as *mut f64
    }

    /// Values held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        // SAFETY: `len` initialised f64 (zero, an earlier output's, or since written) in the
        // live, aligned mapping.
        #[allow(unsafe_code)]
        unsafe {
            std::slice::from_raw_parts(self.ptr(), self.len)
        }
    }

    /// The values, to write.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        // SAFETY: as `as_slice`, borrowed mutably through `self`.
        #[allow(unsafe_code)]
        unsafe {
            std::slice::from_raw_parts_mut(self.ptr(), self.len)
        }
    }
}

impl Mapping {
    /// Unmaps the memory now (not through [`FREED`]).
    fn unmap(mut self) {
        // SAFETY: the mapping made in `new`, unmapped once: `mapped = 0` below tells the
        // drop that follows that it is gone.
        #[cfg(target_os = "linux")]
        #[allow(unsafe_code)]
        unsafe {
            libc::munmap(self.addr as *mut libc::c_void, self.mapped);
        }
        self.mapped = 0;
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        if self.mapped == 0 {
            return; // unmapped already (`unmap`)
        }
        // The same memory under a new owner, kept for reuse; this one then owns nothing.
        let kept = Mapping {
            addr: self.addr,
            mapped: self.mapped,
            len: self.len,
        };
        self.mapped = 0;
        recycle(kept);
    }
}
