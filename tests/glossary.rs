//! `docs/metrics.md` is the glossary the code generates (`spoutlab glossary`).

#[test]
fn docs_metrics_md_is_current() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/metrics.md");
    let on_disk = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        on_disk == spoutlab::glossary::markdown(),
        "docs/metrics.md is out of date: regenerate it with `cargo run --release -- glossary > docs/metrics.md`"
    );
}
