//! A reward program is compiled once per process however many stages read
//! it: the designer's check, the review on its own states, the worker that
//! gets it back as text, the report. Alone in its test binary, so no other
//! test compiles while the counter is read.

use corral_trainer::reward::program::{CheckedProgram, Limits, compilations, sample_states};
use corral_trainer::scenario_file::load;

const PROGRAM: &str = "// Closing in, and the capture.\n\
    fn reward(s) { #{ distance: s.closings(0), capture: 10.0 * s.captures_now } }";

#[test]
fn a_program_is_compiled_once_however_many_stages_read_it() {
    let sc = load("3v1", None).unwrap().scenario;
    let designer_states = sample_states(&sc, 2, 0).unwrap();
    let review_states = sample_states(&sc, 2, 7).unwrap();
    let before = compilations();
    // The designer's reply, checked.
    let checked = CheckedProgram::check(PROGRAM, Limits::default(), &designer_states).unwrap();
    // The review runs the same compiled program on its own states.
    let reviewed = checked.on_states(&review_states).unwrap();
    assert_eq!(reviewed.names(), checked.names());
    // A job spec carries the text; the worker and the report read it back.
    let worker = CheckedProgram::for_scenario(PROGRAM, &sc, Limits::default()).unwrap();
    let report = CheckedProgram::check(PROGRAM, Limits::default(), &review_states).unwrap();
    assert_eq!(report.names(), worker.names());
    assert_eq!(compilations() - before, 1);
    // Other limits are another sandbox: compiled anew.
    let tight = Limits {
        operations: 5_000,
        ..Limits::default()
    };
    CheckedProgram::check(PROGRAM, tight, &designer_states).unwrap();
    assert_eq!(compilations() - before, 2);
    // A program that does not compile is an error every time it is read.
    for _ in 0..2 {
        assert!(
            CheckedProgram::check("fn reward(s) {", Limits::default(), &designer_states).is_err()
        );
    }
}
