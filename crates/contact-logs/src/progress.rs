//! How far a run has got, for a caller that shows it: the library draws nothing itself (the CLI shows a
//! progress bar, Python nothing).

/// Told of the work of a run as it is found and done, from the worker threads.
pub trait Progress: Sync {
    /// `samples` more samples to estimate.
    fn add_work(&self, samples: u64);
    /// `samples` more samples estimated.
    fn done(&self, samples: u64);
}

/// No one watching.
impl Progress for () {
    fn add_work(&self, _: u64) {}
    fn done(&self, _: u64) {}
}
