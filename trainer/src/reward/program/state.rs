//! What a program sees of the game: a snapshot of one step, passed to the
//! script as a native type.

use crate::apollonius::{apollonius_disk, intersection_area};
use crate::reward::RewardInput;
use corral_core::{MAX_PURSUERS, StepInfo, Vec2};
use rhai::{Dynamic, EvalAltResult, FLOAT, INT};

/// A 2-D vector in scripts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V2 {
    /// x.
    pub x: FLOAT,
    /// y.
    pub y: FLOAT,
}

impl From<Vec2> for V2 {
    fn from(v: Vec2) -> Self {
        Self {
            x: f64::from(v.x),
            y: f64::from(v.y),
        }
    }
}

/// What a program sees: a snapshot of one step, passed as a native type.
#[derive(Clone, Debug)]
pub struct ProgramState {
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) pursuers: [V2; MAX_PURSUERS],
    pub(super) prev_pursuers: [V2; MAX_PURSUERS],
    pub(super) evaders: [V2; 8],
    pub(super) prev_evaders: [V2; 8],
    pub(super) actions: [V2; MAX_PURSUERS],
    pub(super) obstacle_distance: [FLOAT; MAX_PURSUERS],
    pub(super) captured: u8,
    pub(super) info: StepInfo,
    pub(super) step: INT,
    pub(super) step_limit: INT,
    pub(super) dt: FLOAT,
    pub(super) capture_radius: FLOAT,
    pub(super) arena: [FLOAT; 2],
    pub(super) speeds: [FLOAT; 2],
    pub(super) n_obstacles: INT,
}

impl ProgramState {
    /// The snapshot of `input`.
    pub fn of(input: &RewardInput<'_>) -> Self {
        let (sc, s) = (input.scenario, input.state);
        let p = sc.params();
        let v2 = |src: &[Vec2]| {
            let mut out = [V2::default(); 8];
            for (o, v) in out.iter_mut().zip(src) {
                *o = V2::from(*v);
            }
            out
        };
        let mut obstacle_distance = [1e9; MAX_PURSUERS];
        for (d, q) in obstacle_distance.iter_mut().zip(s.pursuers()) {
            if let Some(m) = sc
                .obstacles()
                .iter()
                .map(|o| o.distance(*q))
                .reduce(f32::min)
            {
                *d = f64::from(m);
            }
        }
        let captured = s
            .captured()
            .iter()
            .enumerate()
            .fold(0u8, |m, (j, c)| m | (u8::from(*c) << j));
        Self {
            n: s.pursuers().len(),
            m: s.evaders().len(),
            pursuers: v2(s.pursuers()),
            prev_pursuers: v2(s.prev_pursuers()),
            evaders: v2(s.evaders()),
            prev_evaders: v2(s.prev_evaders()),
            actions: v2(input.actions),
            obstacle_distance,
            captured,
            info: *input.info,
            step: s.step() as INT,
            step_limit: p.step_limit as INT,
            dt: f64::from(p.dt),
            capture_radius: f64::from(p.capture_radius),
            arena: [f64::from(p.arena_width), f64::from(p.arena_height)],
            speeds: [f64::from(p.pursuer_speed), f64::from(p.evader_speed)],
            n_obstacles: sc.obstacles().len() as INT,
        }
    }

    pub(super) fn pursuer_index(&self, i: INT) -> Result<usize, Box<EvalAltResult>> {
        usize::try_from(i)
            .ok()
            .filter(|i| *i < self.n)
            .ok_or_else(|| {
                format!(
                    "pursuer index {i} is out of range: there are {} pursuers",
                    self.n
                )
                .into()
            })
    }

    pub(super) fn evader_index(&self, j: INT) -> Result<usize, Box<EvalAltResult>> {
        usize::try_from(j)
            .ok()
            .filter(|j| *j < self.m)
            .ok_or_else(|| {
                format!(
                    "evader index {j} is out of range: there are {} evaders",
                    self.m
                )
                .into()
            })
    }

    /// Angle of pursuer `i` around evader `j` (bearing from the evader).
    pub fn angle_around(&self, j: usize, i: usize) -> FLOAT {
        let (e, p) = (self.evaders[j], self.pursuers[i]);
        (p.y - e.y).atan2(p.x - e.x)
    }

    /// Area of evader `j`'s Apollonius dominance region (0 once captured).
    pub fn apollonius_area(&self, j: usize) -> FLOAT {
        if self.captured & (1 << j) != 0 {
            return 0.0;
        }
        let ratio = self.speeds[1] / self.speeds[0];
        let e = self.evaders[j];
        let disks: Option<Vec<_>> = self.pursuers[..self.n]
            .iter()
            .map(|p| apollonius_disk([e.x, e.y], [p.x, p.y], ratio))
            .collect();
        // A faster evader can outrun everyone: its region is the whole arena.
        disks.map_or(self.arena[0] * self.arena[1], |d| intersection_area(&d))
    }
}

/// A script value as a number: a float, or an integer widened.
pub(super) fn number(v: &Dynamic) -> Option<f64> {
    v.as_float()
        .ok()
        .or_else(|| v.as_int().ok().map(|i| i as f64))
}
