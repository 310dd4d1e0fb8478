//! `corral worker`'s job spec, as a cluster hands it over. One that parses
//! has an id, writes back to the same spec, and its scenario loads or says
//! why.
#![no_main]

use corral_evolve::run_dir::job::JobSpec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let Ok(spec) = JobSpec::parse(text, "fuzz.json") else {
        return;
    };
    let id = spec.id().expect("a parsed spec serialises");
    let again = JobSpec::parse(&spec.to_json().unwrap(), "rewritten").expect("it reads back");
    assert_eq!(again, spec);
    assert_eq!(again.id().unwrap(), id);
    let _ = spec.scenario();
});
