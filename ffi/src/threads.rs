//! The worker threads of one call: a rayon pool whose threads this module spawns itself and
//! joins (`pthread_join`, thread-local destructors included) before the call returns, so no
//! libsdv thread and no pool bookkeeping outlives a call.
//!
//! rayon's own `build_scoped` only waits until each worker's closure has returned (the OS
//! thread may still be exiting), and its `use_current_thread` leaks the calling thread's worker
//! record and its registry (lost for good when that thread exits); neither is used here.

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Mutex;
use std::thread::JoinHandle;

/// Threads per call asked for by `sdv_set_threads` (0 and 1: one).
static THREADS: AtomicU32 = AtomicU32::new(1);

/// The machine's cores as the OS gives them to this process (affinity and cgroup limits
/// included), at least 1.
pub fn cores() -> u32 {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(u32::MAX as usize) as u32)
}

/// Sets the threads per call: `n` (0 meaning 1) capped at the cores.
pub fn set(n: u32) {
    THREADS.store(n.clamp(1, cores()), Ordering::Relaxed);
}

/// The threads each call uses now.
pub fn get() -> u32 {
    THREADS.load(Ordering::Relaxed).max(1)
}

/// The spawned workers, joined when dropped (after the pool, which tells them to exit, so also
/// when the call unwinds).
struct Workers(Mutex<Vec<JoinHandle<()>>>);

impl Drop for Workers {
    fn drop(&mut self) {
        let handles = std::mem::take(self.0.get_mut().unwrap_or_else(|p| p.into_inner()));
        for h in handles {
            let _ = h.join();
        }
    }
}

/// Runs `f` in a pool of [`get`] worker threads (the calling thread waits), and joins every
/// worker before returning. `Err` with the reason when not even one thread can be started.
pub fn parallel<T: Send>(f: impl FnOnce() -> T + Send) -> Result<T, String> {
    let mut f = Some(f);
    let mut n = get() as usize;
    loop {
        let workers = Workers(Mutex::new(Vec::new()));
        let built = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("sdv-worker-{i}"))
            .spawn_handler(|thread| {
                let mut b = std::thread::Builder::new();
                if let Some(name) = thread.name() {
                    b = b.name(name.to_owned());
                }
                let h = b.spawn(move || thread.run())?;
                workers.0.lock().unwrap_or_else(|p| p.into_inner()).push(h);
                Ok(())
            })
            .build();
        let slot = &mut f;
        // The pool is dropped at the end of this closure, before `workers` joins them.
        let result = built.map(move |pool| pool.install(move || slot.take().map(|f| f())));
        drop(workers);
        match result {
            Ok(Some(v)) => return Ok(v),
            Ok(None) => return Err("the worker pool did not run the call".into()),
            Err(e) if n == 1 => return Err(format!("cannot start a worker thread: {e}")),
            Err(_) => n = 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pools_run_the_call_on_their_threads() {
        use rayon::prelude::*;
        let n = parallel(rayon::current_num_threads).unwrap();
        assert!(n >= 1 && n <= cores() as usize);
        let sum = parallel(|| (0..1000u64).into_par_iter().sum::<u64>()).unwrap();
        assert_eq!(sum, 499500);
        let name = parallel(|| std::thread::current().name().map(String::from)).unwrap();
        assert_eq!(name.as_deref(), Some("sdv-worker-0"));
    }

    #[test]
    fn a_panic_inside_the_pool_reaches_the_caller() {
        let r = std::panic::catch_unwind(|| parallel(|| panic!("inside")));
        assert!(r.is_err());
    }
}
