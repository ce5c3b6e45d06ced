//! The thread setting for matrix products.

use std::num::NonZeroUsize;

use faer::Par;

/// How many threads the matrix products of a [`Graph`](crate::Graph) may use.
///
/// Only the GEMMs are parallelised (through faer and the current rayon
/// pool); every other kernel is sequential. With [`Threads::Single`] every
/// result is deterministic run to run. The default is [`Threads::All`]; at
/// the sizes of SAC's networks one thread per independent network (e.g. the
/// two critics on two threads with `rayon::join`) is usually faster than
/// splitting one small GEMM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Threads {
    /// One thread (`faer::Par::Seq`): deterministic.
    Single,
    /// All threads of the current rayon pool.
    #[default]
    All,
    /// A fixed number of threads.
    Count(NonZeroUsize),
}

impl Threads {
    /// From a count as given on a command line: `0` means all cores, `1`
    /// means [`Threads::Single`].
    pub fn from_count(n: usize) -> Self {
        match n {
            0 => Threads::All,
            1 => Threads::Single,
            n => Threads::Count(NonZeroUsize::new(n).unwrap_or(NonZeroUsize::MIN)),
        }
    }

    /// The number of threads this setting stands for right now.
    pub fn count(self) -> usize {
        match self {
            Threads::Single => 1,
            Threads::All => rayon::current_num_threads().max(1),
            Threads::Count(n) => n.get(),
        }
    }

    /// The faer parallelism value.
    pub fn par(self) -> Par {
        match self.count() {
            1 => Par::Seq,
            n => Par::rayon(n),
        }
    }
}
