//! The archive's write side, the [`Indexer`]: reading takes from the folder ([`disk`], with
//! the [`cache`] of recent parses), bringing the index in line with it ([`sync`]), recording
//! every take's outcome ([`record`]), training and swapping generations ([`retrain`]), and
//! whether the folder is there at all ([`root`]).

mod cache;
mod disk;
mod indexer;
mod prefetch;
mod record;
mod retrain;
mod root;
mod sync;

pub use disk::WRITE_GRACE;
pub use indexer::{Indexer, Outcome, TrainDefaults, Writer};
pub use root::{DEFAULT_EMPTY_GRACE, ROOT_CHECK, RootCheck};

#[cfg(test)]
mod tests;
