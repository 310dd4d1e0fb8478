//! The step path's results pinned bit for bit: a digest of whole games (every
//! position, step flag and observation value) over team sizes, both evaders,
//! open and cluttered arenas, in f32 and in fixed point. Speed work on the
//! step must leave these digests as they are: trained actors, recorded
//! results and the firmware's parity depend on the same bits. The f32 value
//! was computed at commit 495e7db, before the step was reworked for speed.
//! The fixed-point value changed once since: the sweeps' bounding-box broad
//! phase dropped 9 false contacts in this grid, where fixed point's rounding
//! of a tiny motion's squared length stopped an agent 0.005 or more away
//! from an obstacle (checked against the exact sweep when it was added).
//! Both changed again when observation layout 2 added the routes round
//! obstacles; without those entries the digests were still the old ones.

use corral_core::{
    EvaderKind, Evaders, ObservationLayout, Obstacle, Real, Rng, Scenario, ScenarioParams, State,
    Vec2, Vector, observe, step,
};

/// FNV-1a over 32-bit words.
struct Digest(u64);

impl Digest {
    fn word(&mut self, x: u32) {
        for b in x.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
    }
}

/// Plays 40 seeds of every game in the grid with random commands (some
/// outside the unit disk) in number type `S`, digesting everything seen.
fn digest<S: Real>(convert: impl Fn(&Scenario) -> Scenario<S>, bits: impl Fn(S) -> u32) -> u64 {
    let landmarks = [
        Obstacle::circle(Vec2::new(-0.4, 0.3), 0.2).unwrap(),
        Obstacle::circle(Vec2::new(0.5, -0.4), 0.2).unwrap(),
        Obstacle::polygon(&[
            Vec2::new(0.0, -0.9),
            Vec2::new(0.3, -0.9),
            Vec2::new(0.3, -0.6),
        ])
        .unwrap(),
    ];
    let mut h = Digest(0xcbf2_9ce4_8422_2325);
    for (n, m) in [(3, 1), (4, 2), (2, 3), (8, 8)] {
        for kind in [EvaderKind::Greedy, EvaderKind::Nonlinear] {
            for obstacles in [&landmarks[..0], &landmarks[..2], &landmarks[..]] {
                let sc =
                    convert(&Scenario::new(&ScenarioParams::new(n, m, kind), obstacles).unwrap());
                let mut out = vec![S::ZERO; ObservationLayout::for_scenario(&sc).len()];
                let mut rng = Rng::new(5);
                for seed in 0..40 {
                    let mut evaders = Evaders::for_scenario(&sc);
                    let mut state = State::reset(&sc, &mut evaders, seed).unwrap();
                    while !state.done() {
                        let actions: Vec<S::Vec> = (0..n)
                            .map(|_| {
                                let v = Vec2::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5));
                                S::Vec::from_vec2(v)
                            })
                            .collect();
                        let info = step(&sc, &mut state, &mut evaders, &actions).unwrap();
                        h.word(
                            u32::from(info.captured_now)
                                | u32::from(info.pursuer_wall) << 8
                                | u32::from(info.teammate_contact) << 16
                                | u32::from(info.evader_obstacle) << 24,
                        );
                        for p in state.pursuers().iter().chain(state.evaders()) {
                            h.word(bits(p.x()));
                            h.word(bits(p.y()));
                        }
                        for i in 0..n {
                            observe(&sc, &state, i, &mut out).unwrap();
                            for v in &out {
                                h.word(bits(*v));
                            }
                        }
                    }
                    h.word(state.step() as u32);
                }
            }
        }
    }
    h.0
}

#[test]
fn f32_games_keep_their_bits() {
    assert_eq!(digest(|sc| sc.clone(), f32::to_bits), 0x26af_e32e_a32f_bce4);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_point_games_keep_their_bits() {
    use corral_core::Fixed;
    let fixed = digest(|sc| sc.convert::<Fixed>().unwrap(), |v| v.to_bits() as u32);
    assert_eq!(fixed, 0xb814_ce8a_028f_79de);
}
