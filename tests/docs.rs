//! The README documents every configuration key and every summary field (docs match behaviour).

use sidewall::config::KEYS;

#[test]
fn readme_documents_every_key_and_summary_field() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    for k in KEYS {
        assert!(
            readme.contains(&format!("`{}`", k.key)),
            "README does not document key `{}`",
            k.key
        );
    }
    let summary = include_str!("../src/run/summary.rs");
    let start = summary.find("pub struct Summary {").unwrap();
    let body = &summary[start..start + summary[start..].find("\n}").unwrap()];
    for line in body.lines().skip(1) {
        if let Some(field) = line
            .trim()
            .strip_prefix("pub ")
            .and_then(|l| l.split(':').next())
        {
            assert!(
                readme.contains(&format!("`{field}`")),
                "README does not document summary field `{field}`"
            );
        }
    }
}
