//! The worker threads (`--jobs`) and the progress bar of a study.
//!
//! Results never depend on the number of threads: every parallel map collects in index
//! order, and every run is deterministic on its own.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A rayon pool of `jobs` threads (0 or none: one per CPU).
pub fn pool(jobs: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let n = match jobs {
        Some(0) => anyhow::bail!("--jobs 0: expected at least 1 thread"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("study-{i}"))
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start {n} worker threads: {e}"))
}

/// A progress bar of `len` runs on stderr (drawn only on a terminal, at most 10 times a
/// second), with a message such as the best cost so far.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr_with_hz(10));
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{bar:30}}] {{pos}}/{{len}} runs, {{elapsed}}, eta {{eta}} {{msg}}"
        ))
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar
}
