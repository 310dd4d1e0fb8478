//! Shortest paths round a scenario's obstacles for the teachers, which ask
//! for many more of them than an observation does: the core's corners
//! ([`Scenario::corners`], the ones the observation routes through) with the
//! shortest path between every two computed once per scenario. A pursuer
//! heading for a point behind a wall flies to the first corner of the
//! shortest path there, so a teacher cuts an evader off round the wall
//! instead of pressing into it.
//!
//! Whether a straight leg is clear is the game's own sweep
//! ([`Scenario::blocked`]), so a leg the roadmap calls clear is one a
//! pursuer can fly. Which corners a point sees is looked up in a grid of
//! small cells (each remembers what its centre sees), which keeps a route
//! query free of sweeps but the one along the straight line; a cell whose
//! centre lies in an obstacle sweeps exactly.

use corral_core::{Route, Scenario, Vec2};

/// Side of the cells that remember which corners their centre sees.
const CELL: f32 = 0.02;

/// The roadmap of one scenario (see the module docs).
#[derive(Clone, Debug)]
pub struct Roadmap {
    scenario: Scenario,
    corners: Vec<Vec2>,
    /// `between[u * n + v]`: the shortest path from corner `u` to corner `v`
    /// through corners; infinite when there is none.
    between: Vec<f32>,
    /// Words of corner bits per cell.
    words: usize,
    /// Which corners each cell's centre sees (`words` words a cell), or
    /// `None` when that centre lies in an obstacle.
    cells: Vec<Option<Vec<u64>>>,
    columns: usize,
    rows: usize,
}

impl Roadmap {
    /// The roadmap of `scenario`; an open arena has no corners and every
    /// route is the straight line.
    #[must_use]
    pub fn new(scenario: &Scenario) -> Self {
        let half = scenario.half_extent();
        let corners: Vec<Vec2> = scenario.corners().collect();
        let n = corners.len();
        let mut between = vec![f32::INFINITY; n * n];
        for u in 0..n {
            between[u * n + u] = 0.0;
            for v in u + 1..n {
                if scenario.corners_see(u, v) {
                    let d = (corners[v] - corners[u]).length();
                    between[u * n + v] = d;
                    between[v * n + u] = d;
                }
            }
        }
        // Floyd-Warshall: a few dozen corners at most.
        for k in 0..n {
            for u in 0..n {
                for v in 0..n {
                    let through = between[u * n + k] + between[k * n + v];
                    if through < between[u * n + v] {
                        between[u * n + v] = through;
                    }
                }
            }
        }
        let words = n.div_ceil(64);
        let (columns, rows) = if n == 0 {
            (0, 0)
        } else {
            (
                (2.0 * half.x / CELL).ceil() as usize,
                (2.0 * half.y / CELL).ceil() as usize,
            )
        };
        let mut map = Self {
            scenario: scenario.clone(),
            corners,
            between,
            words,
            cells: Vec::new(),
            columns,
            rows,
        };
        map.cells = (0..columns * rows)
            .map(|k| {
                let centre = Vec2::new(
                    -half.x + (k % columns) as f32 * CELL + 0.5 * CELL,
                    -half.y + (k / columns) as f32 * CELL + 0.5 * CELL,
                );
                let open = !scenario.obstacles().iter().any(|o| o.contains(centre));
                open.then(|| map.sees_exactly(centre))
            })
            .collect();
        map
    }

    /// The corners of the roadmap.
    #[must_use]
    pub fn corners(&self) -> &[Vec2] {
        &self.corners
    }

    /// The shortest way from `from` to `to`: straight when nothing is in the
    /// way; else through the corners, each leg clear; straight again (into
    /// the obstacle, to slide along it) when no corner path is known.
    #[must_use]
    pub fn route(&self, from: Vec2, to: Vec2) -> Route {
        let straight = Route {
            length: (to - from).length(),
            toward: to,
        };
        if self.corners.is_empty() || !self.scenario.blocked(from, to - from) {
            return straight;
        }
        let (seen_from, seen_to) = (self.sees(from), self.sees(to));
        let n = self.corners.len();
        let mut best: Option<Route> = None;
        for u in bits(&seen_from) {
            let leg = (self.corners[u] - from).length();
            for v in bits(&seen_to) {
                let length = leg + self.between[u * n + v] + (to - self.corners[v]).length();
                if best.is_none_or(|b| length < b.length) {
                    best = Some(Route {
                        length,
                        toward: self.corners[u],
                    });
                }
            }
        }
        best.filter(|b| b.length.is_finite()).unwrap_or(straight)
    }

    /// The unit heading of [`Roadmap::route`] from `from` to `to` (zero when
    /// they coincide).
    #[must_use]
    pub fn heading(&self, from: Vec2, to: Vec2) -> Vec2 {
        (self.route(from, to).toward - from).normalize_or_zero()
    }

    /// Whether this roadmap was made for `scenario`'s arena and obstacles.
    #[must_use]
    pub fn fits(&self, scenario: &Scenario) -> bool {
        scenario.half_extent() == self.scenario.half_extent()
            && scenario.obstacles() == self.scenario.obstacles()
    }

    /// Which corners `p` sees, from its cell when that cell's centre is in
    /// the open.
    fn sees(&self, p: Vec2) -> Vec<u64> {
        let half = self.scenario.half_extent();
        let column = ((p.x + half.x) / CELL).floor();
        let row = ((p.y + half.y) / CELL).floor();
        if column >= 0.0 && row >= 0.0 {
            let (column, row) = (column as usize, row as usize);
            if column < self.columns
                && row < self.rows
                && let Some(Some(seen)) = self.cells.get(row * self.columns + column)
            {
                return seen.clone();
            }
        }
        self.sees_exactly(p)
    }

    fn sees_exactly(&self, p: Vec2) -> Vec<u64> {
        let mut seen = vec![0u64; self.words];
        for (u, c) in self.corners.iter().enumerate() {
            if !self.scenario.blocked(p, *c - p) {
                seen[u / 64] |= 1 << (u % 64);
            }
        }
        seen
    }
}

/// The indices of the set bits.
fn bits(words: &[u64]) -> impl Iterator<Item = usize> + '_ {
    words.iter().enumerate().flat_map(|(w, word)| {
        let mut rest = *word;
        std::iter::from_fn(move || {
            (rest != 0).then(|| {
                let b = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                w * 64 + b
            })
        })
    })
}
