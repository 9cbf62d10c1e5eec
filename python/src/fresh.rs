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
