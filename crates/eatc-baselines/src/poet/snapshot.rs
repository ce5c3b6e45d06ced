//! Copying an agent through [`Persist`]: save it into a fresh temporary
//! directory, load that into another agent. The copy is the agent's whole
//! training state — weights, optimiser moments, counters and its
//! replay buffer.

use eatc_core::{Persist, PersistError};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

static NEXT: AtomicU64 = AtomicU64::new(0);

/// An agent's saved state in a temporary directory under
/// [`std::env::temp_dir`], removed when dropped.
pub(crate) struct Snapshot {
    dir: PathBuf,
}

impl Snapshot {
    /// Save `agent` into a new temporary directory.
    pub(crate) fn take(agent: &dyn Persist) -> Result<Self, PersistError> {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("eatc-poet-copy-{}-{n}", std::process::id()));
        // a leftover of a crashed process with a recycled pid
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|source| PersistError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let snap = Snapshot { dir };
        agent.save(&snap.dir)?;
        Ok(snap)
    }

    /// Load the saved state into `agent`.
    pub(crate) fn restore_into(&self, agent: &mut dyn Persist) -> Result<(), PersistError> {
        agent.load(&self.dir)
    }
}

impl Drop for Snapshot {
    fn drop(&mut self) {
        if let Err(e) = std::fs::remove_dir_all(&self.dir) {
            tracing::warn!("poet: could not remove {}: {e}", self.dir.display());
        }
    }
}
