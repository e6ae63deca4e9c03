//! The worker pool: a map over items on `jobs` threads, in the items' order, with a progress bar.

use crate::interrupt::Interrupt;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

/// A `--jobs` value that cannot be run.
#[derive(Debug, thiserror::Error)]
#[error("--jobs {jobs}: {why}")]
pub struct JobsError {
    pub jobs: usize,
    pub why: String,
}

/// How many cores this machine has (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// The most parallel jobs a run may ask for: 4 per core (more only thrash the machine).
pub fn max_jobs() -> usize {
    4 * cores()
}

/// `jobs` if it is between 1 and [`max_jobs`].
pub fn check_jobs(jobs: usize) -> Result<usize, JobsError> {
    let max = max_jobs();
    if jobs == 0 || jobs > max {
        return Err(JobsError {
            jobs,
            why: format!("must be between 1 and {max} (4 × the {} cores of this machine)", cores()),
        });
    }
    Ok(jobs)
}

/// A progress bar over `n` items called `what` (on stderr, drawn only on a terminal); hidden
/// unless `show`.
pub fn progress_bar(show: bool, n: usize, what: &str) -> ProgressBar {
    let pb = if show { ProgressBar::new(n as u64) } else { ProgressBar::hidden() };
    let template = format!("{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {what} ({{eta}} left) {{msg}}");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// `f` over `items` on `jobs` threads of their own, the results in the items' order; `bar`
/// advances per item. A thread that ends its share takes over part of another's (work
/// stealing), so no thread waits for a slow item of another; parallel code inside `f` runs on
/// the same threads.
pub fn par_map<T: Sync, R: Send>(
    jobs: usize,
    items: &[T],
    bar: &ProgressBar,
    f: impl Fn(&T) -> R + Sync + Send,
) -> Result<Vec<R>, JobsError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(check_jobs(jobs)?)
        .build()
        .map_err(|e| JobsError {
            jobs,
            why: format!("cannot start the worker threads: {e}"),
        })?;
    let out = pool.install(|| {
        items
            .par_iter()
            .map(|x| {
                let r = f(x);
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    Ok(out)
}

/// [`par_map`] that starts no item once `stop` is set: those items give `None`.
pub fn par_map_until<T: Sync, R: Send>(
    jobs: usize,
    items: &[T],
    bar: &ProgressBar,
    stop: &Interrupt,
    f: impl Fn(&T) -> R + Sync + Send,
) -> Result<Vec<Option<R>>, JobsError> {
    par_map(jobs, items, bar, |x| stop.signal().is_none().then(|| f(x)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The results come in the items' order whatever the threads; `--jobs` out of range is
    /// refused by name.
    #[test]
    fn results_keep_the_items_order_and_bad_jobs_are_refused() {
        let items: Vec<u64> = (0..200).collect();
        let bar = progress_bar(false, items.len(), "items");
        let out = par_map(3.min(max_jobs()), &items, &bar, |&x| {
            // uneven work, so that the threads end out of order
            std::thread::sleep(std::time::Duration::from_micros((x * 37) % 500));
            x * x
        })
        .expect("runs");
        assert_eq!(out, items.iter().map(|x| x * x).collect::<Vec<_>>());
        let e = par_map(0, &items, &bar, |&x| x).expect_err("0 jobs");
        assert!(e.to_string().starts_with("--jobs 0: must be between 1 and"), "{e}");
        assert!(check_jobs(max_jobs() + 1).is_err());
    }

    /// Once the interrupt is set no item starts: the items under way end, the others are None.
    #[test]
    fn an_interrupt_starts_no_new_item() {
        let items: Vec<usize> = (0..50).collect();
        let bar = progress_bar(false, items.len(), "items");
        let stop = Interrupt::default();
        let out = par_map_until(1, &items, &bar, &stop, |&x| {
            if x == 9 {
                stop.raise(15);
            }
            x
        })
        .expect("runs");
        let ran: Vec<usize> = out.iter().flatten().copied().collect();
        assert_eq!(
            ran,
            (0..10).collect::<Vec<_>>(),
            "one job: the items in order, up to the one that raised it"
        );
        assert!(out[10..].iter().all(Option::is_none));
    }
}
