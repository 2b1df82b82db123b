//! The scheduler: jobs in order, at most so many at once, within a memory
//! budget.

use std::sync::{Condvar, Mutex};

/// The schedule: run `work(i)` for every `i` in `0..estimates.len()`, at
/// most `jobs` at once, starting them in order, each only when the running
/// ones' estimates plus its own fit in `budget` (or nothing runs). Returns
/// the results by index, and the largest number of jobs that ran at once.
pub fn schedule<T: Send>(estimates: &[u64], jobs: usize, budget: u64, work: impl Fn(usize) -> T + Sync) -> (Vec<T>, usize) {
    struct State {
        next: usize,
        running: usize,
        bytes: u64,
        peak: usize,
    }
    let n = estimates.len();
    let state = Mutex::new(State { next: 0, running: 0, bytes: 0, peak: 0 });
    let cv = Condvar::new();
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut st = state.lock().expect("scheduler lock");
                        loop {
                            if st.next >= n {
                                break None;
                            }
                            let e = estimates[st.next];
                            if st.running == 0 || st.bytes.saturating_add(e) <= budget {
                                let i = st.next;
                                st.next += 1;
                                st.running += 1;
                                st.bytes += e;
                                st.peak = st.peak.max(st.running);
                                break Some(i);
                            }
                            st = cv.wait(st).expect("scheduler lock");
                        }
                    };
                    let Some(i) = i else { return };
                    // A panicking job must not leave the others waiting.
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(i)));
                    super::memory::release_freed();
                    {
                        let mut st = state.lock().expect("scheduler lock");
                        st.running -= 1;
                        st.bytes -= estimates[i];
                    }
                    cv.notify_all();
                    match r {
                        Ok(v) => results.lock().expect("results lock")[i] = Some(v),
                        Err(p) => std::panic::resume_unwind(p),
                    }
                }
            });
        }
    });
    let peak = state.into_inner().expect("scheduler lock").peak;
    (results.into_inner().expect("results lock").into_iter().map(|r| r.expect("every job ran")).collect(), peak)
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
    use std::time::Duration;

    use super::schedule;

    #[test]
    fn keeps_order_and_budget() {
        let est = [10, 60, 50, 10, 100];
        let live = AtomicU64::new(0);
        let (r, peak) = schedule(&est, 4, 100, |i| {
            let now = live.fetch_add(est[i], Ordering::SeqCst) + est[i];
            assert!(now <= 100 || now == est[i], "over budget: {now}");
            std::thread::sleep(Duration::from_millis(20));
            live.fetch_sub(est[i], Ordering::SeqCst);
            i * 2
        });
        assert_eq!(r, [0, 2, 4, 6, 8]);
        assert!((1..=4).contains(&peak));
    }

    #[test]
    fn a_job_over_the_budget_runs_alone() {
        let est = [10, 500, 10];
        let running = AtomicUsize::new(0);
        let (_, peak) = schedule(&est, 3, 100, |i| {
            let n = running.fetch_add(1, Ordering::SeqCst) + 1;
            if i == 1 {
                assert_eq!(n, 1, "the big job shares the budget");
            }
            std::thread::sleep(Duration::from_millis(20));
            running.fetch_sub(1, Ordering::SeqCst);
        });
        assert_eq!(peak, 1, "the jobs around it wait for it");
    }

    #[test]
    fn jobs_bound_concurrency_and_nothing_is_fine() {
        let running = AtomicUsize::new(0);
        let (r, peak) = schedule(&[1; 8], 2, u64::MAX, |i| {
            let n = running.fetch_add(1, Ordering::SeqCst) + 1;
            assert!(n <= 2);
            std::thread::sleep(Duration::from_millis(5));
            running.fetch_sub(1, Ordering::SeqCst);
            i
        });
        assert_eq!(r, (0..8).collect::<Vec<_>>());
        assert!(peak <= 2);
        let (empty, peak) = schedule(&[], 4, 1, |i| i);
        assert!(empty.is_empty());
        assert_eq!(peak, 0);
    }
}
