//! The one worker pool of the study: a map over items on `jobs` threads with a progress bar.

use crate::error::StudyError;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

/// How many cores this machine has (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// The most parallel jobs a run may ask for: 4 per core (more only thrash the machine).
pub fn max_jobs() -> usize {
    4 * cores()
}

/// `jobs` if it is between 1 and [`max_jobs`]; the error names `--jobs`.
pub fn check_jobs(jobs: usize) -> Result<usize, StudyError> {
    let max = max_jobs();
    if jobs == 0 || jobs > max {
        return Err(StudyError::invalid(
            format!("--jobs {jobs}"),
            format!("must be between 1 and {max} (4 × the {} cores of this machine)", cores()),
        ));
    }
    Ok(jobs)
}

/// A progress bar over `n` items called `what`; hidden unless `show`.
pub fn progress_bar(show: bool, n: usize, what: &str) -> ProgressBar {
    let pb = if show { ProgressBar::new(n as u64) } else { ProgressBar::hidden() };
    let template = format!("{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {what} ({{eta}} left) {{msg}}");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// `f` over `items` on `jobs` threads, in the items' order, advancing `bar` per item.
pub fn par_map<T: Sync, R: Send>(
    jobs: usize,
    items: &[T],
    bar: &ProgressBar,
    f: impl Fn(&T) -> R + Sync + Send,
) -> Result<Vec<R>, StudyError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(check_jobs(jobs)?)
        .build()
        .map_err(|e| StudyError::invalid(format!("--jobs {jobs}"), format!("cannot start the worker threads: {e}")))?;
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
