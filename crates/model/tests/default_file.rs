//! models/digitus-hand.toml is the default hand written out; it must not
//! drift from the embedded model. Regenerate it with
//! `digitus scale --hand-length 182 --hand-breadth 85 --out models/digitus-hand.toml`.

use digitus_model::{file, hand};
use std::path::PathBuf;

#[test]
fn models_file_is_the_embedded_default_hand() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/digitus-hand.toml");
    let on_disk =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let embedded = file::to_string(&hand::default_hand()).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        on_disk == embedded,
        "{} is stale: regenerate it (see this test's doc)",
        path.display()
    );
    let read = file::read(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(read.mechanisms, hand::default_hand().mechanisms);
}
