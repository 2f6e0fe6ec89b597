//! The documentation stands on its own: every "SPEC x.y" cited anywhere in the repository
//! names a section of docs/SPEC.md, and no link leaves the repository for a sibling folder.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().to_string();
        if path.is_dir() {
            if !matches!(
                name.as_str(),
                "target" | "node_modules" | "output" | "figures"
            ) {
                files(&path, out);
            }
        } else if [
            ".rs", ".md", ".yaml", ".js", ".mjs", ".sql", ".html", ".toml",
        ]
        .iter()
        .any(|ext| name.ends_with(ext))
        {
            out.push(path);
        }
    }
}

#[test]
fn every_cited_spec_section_exists_and_nothing_links_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let spec = std::fs::read_to_string(root.join("docs/SPEC.md")).unwrap();
    let mut paths = vec![root.join("README.md")];
    for dir in [
        "src",
        "docs",
        "api",
        "static",
        "tests",
        "migrations",
        "benches",
    ] {
        files(&root.join(dir), &mut paths);
    }
    let mut cited = 0;
    for path in &paths {
        let text = std::fs::read_to_string(path).unwrap();
        let shown = path.strip_prefix(root).unwrap().display();
        let sibling = concat!("..", "/shared");
        assert!(
            !text.contains(sibling),
            "{shown} links outside the repository"
        );
        for rest in text.split("SPEC ").skip(1) {
            let number: String = rest
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let number = number.trim_end_matches('.');
            let Some((section, sub)) = number.split_once('.') else {
                continue; // a whole section, or prose such as "SPEC x.y"
            };
            let heading = format!("\n### {section}.{sub} ");
            assert!(
                spec.contains(&heading),
                "{shown} cites SPEC {number}, which docs/SPEC.md does not have"
            );
            cited += 1;
        }
    }
    assert!(cited > 100, "only {cited} citations found");
}
