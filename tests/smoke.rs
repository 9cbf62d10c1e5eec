//! Cross-crate integration tests (placeholder until the chain lands).
#[test]
fn workspace_builds() {}
