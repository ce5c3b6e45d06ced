//! Random and mutated URDF text loads to an error, never a panic or a stack
//! overflow.

use eatc_arm::{Chain, MeshPolicy};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn a_mutated_urdf_is_an_error_or_a_chain(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..12),
        cut in any::<usize>(),
    ) {
        let mut b = eatc_arm::ARM7_URDF.as_bytes().to_vec();
        for (i, v) in edits {
            let n = b.len();
            b[i % n] = v;
        }
        if cut % 3 == 0 {
            let n = b.len();
            b.truncate(cut / 3 % (n + 1));
        }
        let text = String::from_utf8_lossy(&b);
        for tip in [None, Some("panda_link8")] {
            if let Ok(chain) = Chain::from_urdf_str(&text, tip, MeshPolicy::Ignore) {
                let q = vec![0.1; chain.dof()];
                let _ = eatc_arm::cli::fk_json_chain(&chain, &q);
            }
        }
    }

    #[test]
    fn random_text_is_an_error(text in "(<[a-z/!?]{0,6}( [a-z]{1,4}=\"[-0-9. a-z]{0,8}\")*/?>|[^<]{0,5}){0,40}") {
        let _ = Chain::from_urdf_str(&text, None, MeshPolicy::Ignore);
    }

    #[test]
    fn deep_nesting_of_any_element_is_an_error(n in 65usize..3000, tag in "(link|joint|robot|x)") {
        let text = format!("<robot name=\"r\">{}{}</robot>", format!("<{tag}>").repeat(n), format!("</{tag}>").repeat(n));
        prop_assert!(Chain::from_urdf_str(&text, None, MeshPolicy::Ignore).is_err());
    }
}
