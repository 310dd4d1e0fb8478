//! Scenario files. One that loads must also place its agents or say why,
//! and play a whole episode of greedy pursuit with observations of every
//! pursuer, without a panic.
#![no_main]

use corral_core::{Game, GreedyPursuit, ObservationLayout, Vec2};
use corral_trainer::scenario_file;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let _ = scenario_file::parse_evader(text);
    let Ok(named) = scenario_file::parse(text, "fuzz.toml") else {
        return;
    };
    let scenario = &named.scenario;
    let Ok(mut game) = Game::new(scenario, 7) else {
        return;
    };
    let n = scenario.pursuers();
    let mut actions = vec![Vec2::ZERO; n];
    let mut obs = vec![0.0f32; n * ObservationLayout::for_scenario(scenario).len()];
    while !game.state().done() {
        game.observe_team(&mut obs)
            .expect("a buffer of the layout's size");
        if GreedyPursuit::default()
            .act(scenario, game.state(), &mut actions)
            .is_err()
        {
            return;
        }
        if game.step(&actions).is_err() {
            return;
        }
    }
});
