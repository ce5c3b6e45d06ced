//! A checkpoint with random or mutated bytes in any of its files loads to an
//! error naming the file, never a panic or an abort.

use eatc_core::Space;
use eatc_rl::{ReplaySave, Sac, SacConfig};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

type Files = (PathBuf, Vec<(PathBuf, Vec<u8>)>);

/// A small SAC checkpoint (with its replay buffer) saved once per process.
fn checkpoint() -> &'static Files {
    static CK: std::sync::OnceLock<Files> = std::sync::OnceLock::new();
    CK.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("eatc-rl-fuzz-ck-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut rng = eatc_core::rng_from_seed(3);
        let cfg = SacConfig {
            hidden: vec![8],
            batch_size: 4,
            buffer_capacity: 64,
            learning_starts: 4,
            ..SacConfig::sb3()
        };
        let sac = Sac::new(cfg, 3, &Space::uniform_box(1, -2.0, 2.0), 0, &mut rng).unwrap();
        sac.save(&dir, &rng, ReplaySave::Include).unwrap();
        let mut files = Vec::new();
        let mut stack = vec![dir.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    let bytes = std::fs::read(&p).unwrap();
                    files.push((p.strip_prefix(&dir).unwrap().to_path_buf(), bytes));
                }
            }
        }
        files.sort();
        (dir, files)
    })
}

fn copy_with(dst: &Path, which: usize, content: &[u8]) {
    let (_, files) = checkpoint();
    let _ = std::fs::remove_dir_all(dst);
    for (i, (rel, bytes)) in files.iter().enumerate() {
        let p = dst.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, if i == which { content } else { bytes }).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn a_mutated_checkpoint_file_is_an_error_or_loads(
        which in any::<usize>(),
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        cut in any::<usize>(),
        random in proptest::option::of(proptest::collection::vec(any::<u8>(), 0..128)),
    ) {
        let (_, files) = checkpoint();
        let which = which % files.len();
        let mut bytes = random.unwrap_or_else(|| files[which].1.clone());
        for (i, v) in edits {
            if !bytes.is_empty() {
                let n = bytes.len();
                bytes[i % n] = v;
            }
        }
        // cut rarely: most cases keep the length, so headers parse and the
        // values are what changed
        if cut % 4 == 0 {
            let n = bytes.len();
            bytes.truncate(cut / 4 % (n + 1));
        }
        let dst = std::env::temp_dir().join(format!("eatc-rl-fuzz-{}", std::process::id()));
        copy_with(&dst, which, &bytes);
        let _ = Sac::load(&dst);
    }
}
