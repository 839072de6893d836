//! The shipped default scenario equals the built-in one.

use serra_motion::scenario::Scenario;

#[test]
fn default_scenario_fixture_equals_builtin() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenarios/default.json"
    );
    if std::env::var_os("SERRA_BLESS").is_some() {
        let text = serde_json::to_string_pretty(&Scenario::builtin()).unwrap();
        std::fs::write(path, text + "\n").unwrap();
    }
    let s = Scenario::from_file(std::path::Path::new(path)).unwrap();
    assert_eq!(s, Scenario::builtin());
}
