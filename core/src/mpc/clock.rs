//! The clocks of a control step: the wall time (the time limit, the real-time figures) and the
//! calling thread's CPU time (the step's own cost, without the time the thread waited for a
//! core on a busy machine).

use cpu_time::ThreadTime;
use std::time::Instant;

/// Started at the beginning of a step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepClock {
    wall: Instant,
    cpu: Option<ThreadTime>,
}

impl StepClock {
    pub fn start() -> Self {
        StepClock {
            wall: Instant::now(),
            cpu: ThreadTime::try_now().ok(),
        }
    }
    /// Wall time since the start (s).
    pub fn wall(&self) -> f64 {
        self.wall.elapsed().as_secs_f64()
    }
    /// The thread's CPU time since the start (s); None where the platform has no thread clock.
    pub fn cpu(&self) -> Option<f64> {
        self.cpu?.try_elapsed().ok().map(|d| d.as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A thread that sleeps spends wall time but no CPU time; one that computes spends both, the
    /// CPU time never more than the wall time.
    #[test]
    fn cpu_time_leaves_out_the_time_the_thread_waits() {
        let c = StepClock::start();
        std::thread::sleep(std::time::Duration::from_millis(30));
        let (wall, cpu) = (c.wall(), c.cpu().expect("a thread clock on this platform"));
        assert!(wall >= 0.03 && cpu < 0.01, "wall {wall} s, cpu {cpu} s");
        // computing until 10 ms of CPU time (however long a busy machine takes to give them)
        let c = StepClock::start();
        let mut x = 0.0_f64;
        while c.cpu().is_some_and(|t| t < 0.01) && c.wall() < 10.0 {
            x = std::hint::black_box(x + 1.0).sqrt();
        }
        let (cpu, wall) = (c.cpu().expect("a thread clock"), c.wall());
        assert!(cpu >= 0.01 && wall >= cpu - 1e-3, "cpu {cpu} s of {wall} s wall");
    }
}
