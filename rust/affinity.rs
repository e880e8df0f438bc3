//! Where the render pool's threads run: one CPU each, where the pool has
//! a thread for every CPU the process may run on (Linux).
//!
//! Why: on a machine with few cores, a render that follows a pause (a
//! sleep, or NumPy work on one core) finds its workers asleep, and Linux may
//! wake a worker on the CPU of the thread that woke it, busy with the
//! render, while the other CPU idles. The two workers then share one CPU
//! for much of the frame, yielding to each other. On the CI-type 2-core
//! EPYC, with 20 ms of sleep before each frame, the 20,224-triangle sphere in
//! flat at 1080p took 7.17 ms free and 5.85 ms bound (3.59 back to back),
//! with 62 context switches a frame against 12 (docs/gaps.md,
//! docs/profile.md sixteenth round). Bound, the workers cannot be stacked.
//!
//! A pool smaller than the set is left free: bound to the set's first CPUs,
//! several such processes would crowd those while the others idle. Bound,
//! a pool of every CPU puts one worker of each such process on each CPU,
//! as the scheduler's balancing would, and as OpenMP's `OMP_PROC_BIND=spread`
//! binds; back to back, frames took the same time bound and free (docs/gaps.md).
//! `RASTER_BIND_THREADS=0` turns it off.

/// The CPUs to bind a pool of `threads` workers to, worker `i` to `cpus[i]`:
/// the process's `allowed` CPUs where there are as many as workers (and more
/// than one), unless `setting` (the environment variable's value) is `0`.
pub fn binding(threads: usize, allowed: &[usize], setting: Option<&str>) -> Option<Vec<usize>> {
    (threads > 1 && threads == allowed.len() && setting != Some("0")).then(|| allowed.to_vec())
}

/// The CPUs this process may run on, in order; empty where that is not known.
#[cfg(target_os = "linux")]
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid, empty set, filled in by the call.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize).filter(|&c| libc::CPU_ISSET(c, &set)).collect()
    }
}
#[cfg(not(target_os = "linux"))]
pub fn allowed_cpus() -> Vec<usize> {
    Vec::new()
}

/// Run the calling thread on `cpu` alone from now on. A failure (the CPU
/// taken away since) leaves the thread where it was: binding is a hint.
#[cfg(target_os = "linux")]
pub fn bind_current_thread(cpu: usize) {
    // SAFETY: as in `allowed_cpus`; CPU_SET is given a CPU below CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if cpu < libc::CPU_SETSIZE as usize {
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        }
    }
}
#[cfg(not(target_os = "linux"))]
pub fn bind_current_thread(_cpu: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binds_a_pool_of_every_allowed_cpu_and_no_other() {
        assert_eq!(binding(2, &[0, 1], None), Some(vec![0, 1]));
        assert_eq!(binding(3, &[2, 5, 7], Some("1")), Some(vec![2, 5, 7]));
        // Fewer workers than CPUs, more, one, or turned off: left free.
        assert_eq!(binding(2, &[0, 1, 2, 3], None), None);
        assert_eq!(binding(4, &[0, 1], None), None);
        assert_eq!(binding(1, &[3], None), None);
        assert_eq!(binding(2, &[0, 1], Some("0")), None);
        assert_eq!(binding(2, &[], None), None);
    }

    /// A bound thread reports the one CPU it was bound to (where the
    /// process may run on two or more CPUs, and so binding means something).
    #[cfg(target_os = "linux")]
    #[test]
    fn a_bound_thread_runs_on_its_cpu_alone() {
        let allowed = allowed_cpus();
        if allowed.len() < 2 {
            eprintln!("skipped: this process may run on {} CPU(s)", allowed.len());
            return;
        }
        let last = *allowed.last().unwrap();
        let seen = std::thread::spawn(move || {
            bind_current_thread(last);
            allowed_cpus()
        })
        .join()
        .unwrap();
        assert_eq!(seen, vec![last]);
        // The spawning thread keeps its own set.
        assert_eq!(allowed_cpus(), allowed);
    }
}
