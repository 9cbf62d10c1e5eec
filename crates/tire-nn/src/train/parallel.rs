//! Independent training jobs on scoped threads.

/// Runs `jobs` closures on up to `threads` scoped threads; results in job order, whatever
/// the thread count. A panicking job is re-raised on the caller's thread.
pub fn parallel<T: Send>(jobs: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = threads.clamp(1, jobs.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<Option<T>> = (0..jobs).map(|_| None).collect();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let job = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if job >= jobs {
                            break;
                        }
                        out.push((job, f(job)));
                    }
                    out
                })
            })
            .collect();
        for h in handles {
            // A panicking job is a bug in this module; re-raise it on the caller's thread.
            for (job, r) in h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)) {
                results[job] = Some(r);
            }
        }
    });
    results.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_job_order_whatever_the_thread_count() {
        let squares: Vec<usize> = (0..23).map(|j| j * j).collect();
        for threads in [1, 2, 5, 64] {
            assert_eq!(
                parallel(23, threads, |j| j * j),
                squares,
                "{threads} threads"
            );
        }
        assert!(parallel(0, 4, |j| j).is_empty());
    }
}
