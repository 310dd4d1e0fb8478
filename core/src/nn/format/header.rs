//! The actor file format: a little-endian blob that firmware can
//! `include_bytes!` and run in place. Version 1 holds f32 layers, version 2
//! int8 layers (a quantised actor), version 3 layers of either type whose
//! output corrects a base policy (byte 52; the layer table's weight type
//! says which), version 4 wide int8 layers (the int8 values laid out for the
//! DSP kernel, `wide.rs`), with or without a base policy, version 5 any of
//! these with how the weights started recorded (byte 53: distilled from a
//! teacher), version 6 any of these on the target-choice base policy (byte
//! 52 = 2: the last layer scores each evader, and the pursuer flies at the
//! free one scored highest), version 7 any of these with how agents start
//! recorded (a block of 24 bytes between the parameters and the checksum:
//! the placement and the start distances, so a game with other starts
//! refuses the actor). The header and layer table are otherwise the same.
//! Writers use the oldest version that holds the actor, so a core that
//! predates version 3 still runs every actor without a base policy that
//! records no start. Parsing never copies and never reads out of bounds;
//! every malformed blob is an [`ActorError`].
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic `CRLA` |
//! | 4 | 2 | format version (1: f32, 2: int8, 3: on a base policy, 4: wide int8, 5: with how its weights started, 6: target choice, 7: with how agents start) |
//! | 6 | 2 | layer count `L` (1 to 16) |
//! | 8 | 1 | observation layout version |
//! | 9 | 3 | layout: pursuers, evaders, obstacle slots |
//! | 12 | 1 | pursuer this actor was trained for (255: any, shared parameters) |
//! | 13 | 1 | evader strategy trained against (0 nonlinear, 1 greedy) |
//! | 14 | 2 | step limit |
//! | 16 | 24 | f32: arena width, arena height, pursuer speed, evader speed, dt, capture radius |
//! | 40 | 8 | training run id |
//! | 48 | 4 | parameter bytes `P` |
//! | 52 | 1 | base policy (version 3: 1 greedy pursuit; versions 4 and 5: 0 none or 1; versions 6 and 7: 2 target choice; before: reserved, zero) |
//! | 53 | 1 | how the weights started (versions 5 to 7: 0 from scratch, 1 distilled from a teacher; before: reserved, zero) |
//! | 54 | 2 | reserved, zero |
//! | 56 | 8 L | per layer: u16 inputs, u16 outputs, u8 activation, u8 weight type, u16 reserved (zero) |
//! | 56 + 8 L | P | per layer: its parameters |
//! | 56 + 8 L + P | 24 | version 7 only, how agents start: u8 placement (0 uniform, 1 ring), 3 reserved (zero), f32: the ring's evader half width and pursuer band (zero when uniform), min separation, min start distance, agent radius |
//! | end - 4 | 4 | CRC-32 of every byte before it |
//!
//! This file holds the header, the layer table, what a file says about
//! itself ([`ActorMeta`]), the errors, and the byte helpers the parser and
//! the writers share; `f32.rs`, `int8.rs` and `wide.rs` hold each version's layers and
//! `file.rs` checks and writes whole files.

use crate::game::observation::ObservationLayout;
use crate::game::params::{EvaderKind, Placement, ScenarioParams};
use crate::game::scenario::Scenario;
use crate::num::real::Real;
use core::fmt;

/// The format version of float actors.
pub const ACTOR_FORMAT_VERSION: u16 = 1;
/// The format version of int8 (quantised) actors.
pub const INT8_ACTOR_FORMAT_VERSION: u16 = 2;
/// The format version of actors that correct a base policy, either weight type.
pub const BASE_POLICY_FORMAT_VERSION: u16 = 3;
/// The format version of wide int8 actors, with or without a base policy.
pub const WIDE_ACTOR_FORMAT_VERSION: u16 = 4;
/// The format version of actors that record how their weights started
/// (any weight type, with or without a base policy).
pub const INIT_FORMAT_VERSION: u16 = 5;
/// The format version of target-choice actors (any weight type and start).
pub const TARGET_CHOICE_FORMAT_VERSION: u16 = 6;
/// The format version of actors that record how agents start (any weight
/// type, base policy and start of the weights).
pub const STARTS_FORMAT_VERSION: u16 = 7;
/// Bytes of the block that records how agents start (version 7).
pub(super) const STARTS: usize = 24;
pub(super) const MAGIC: [u8; 4] = *b"CRLA";
pub(super) const HEADER: usize = 56;
pub(super) const LAYER_ENTRY: usize = 8;
pub(super) const CRC: usize = 4;
/// Most layers in an actor.
pub const MAX_LAYERS: usize = 16;
/// Widest layer an actor may have.
pub const MAX_WIDTH: usize = 1024;
/// Agent byte meaning "any pursuer" (parameters shared by the team).
pub(super) const ANY_AGENT: u8 = 255;

/// Nonlinearity after a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
#[repr(u8)]
pub enum Activation {
    /// None.
    Identity = 0,
    /// `max(x, 0)`.
    Relu = 1,
    /// `tanh(x)`.
    Tanh = 2,
}

impl Activation {
    pub(super) fn from_code(code: u8) -> Option<Self> {
        [Self::Identity, Self::Relu, Self::Tanh]
            .into_iter()
            .find(|a| *a as u8 == code)
    }
}

/// What turns an actor's outputs into a command. Two outputs are added to
/// nothing (they are the command) or to a policy computed from the same
/// observation, so the network only learns a correction to it, and the sum
/// is limited to the unit disk. With a target choice the network scores the
/// evaders instead and the pursuer flies at full speed toward the free one
/// scored highest: the network decides only who chases whom.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
#[repr(u8)]
pub enum BasePolicy {
    /// The output is the command.
    #[default]
    None = 0,
    /// Greedy pursuit of the nearest free evader (eq. 9), from the
    /// observation ([`crate::greedy_command`]).
    Greedy = 1,
    /// One output per evader; the command is the unit heading toward the
    /// free evader with the highest output, along its route round the
    /// obstacles when there are any ([`crate::chosen_command`]).
    #[cfg_attr(feature = "serde", serde(rename = "target-choice"))]
    TargetChoice = 2,
}

impl BasePolicy {
    /// Every base policy, in code order.
    pub const ALL: [Self; 3] = [Self::None, Self::Greedy, Self::TargetChoice];

    pub(super) fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|b| *b as u8 == code)
    }

    /// The name used in configs and on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Greedy => "greedy",
            Self::TargetChoice => "target-choice",
        }
    }

    /// Outputs the actor's last layer gives on this base policy for
    /// observations of `layout`: a velocity, or a score per evader.
    #[must_use]
    pub fn outputs(self, layout: &ObservationLayout) -> usize {
        match self {
            Self::None | Self::Greedy => 2,
            Self::TargetChoice => usize::from(layout.evaders),
        }
    }

    /// The base policy called `name`, if there is one.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.name() == name)
    }
}

/// How an actor's weights started: random, or distilled from a teacher (a
/// team policy that reads the whole state) and then fine-tuned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
#[repr(u8)]
pub enum Init {
    /// Random weights.
    #[default]
    Scratch = 0,
    /// Distilled from the scenario's teacher, then fine-tuned.
    Teacher = 1,
}

impl Init {
    /// Every start, in code order.
    pub const ALL: [Self; 2] = [Self::Scratch, Self::Teacher];

    pub(super) fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|i| *i as u8 == code)
    }

    /// The name in configs, manifests and on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Scratch => "scratch",
            Self::Teacher => "teacher",
        }
    }
}

/// How a layer's parameters are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
#[repr(u8)]
pub enum WeightType {
    /// 32-bit floats.
    F32 = 0,
    /// int8 weights with int32 biases and requantisation parameters.
    Int8 = 1,
    /// The same int8 values laid out for the DSP kernel: weights stored as
    /// int16, requantisation with one rounding (version 4).
    Wide = 2,
}

impl WeightType {
    pub(super) fn from_code(code: u8) -> Option<Self> {
        [Self::F32, Self::Int8, Self::Wide]
            .into_iter()
            .find(|w| *w as u8 == code)
    }
}

/// The scenario an actor was trained in, as recorded in its file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioSummary {
    /// Evader strategy trained against.
    pub evader: EvaderKind,
    /// Step limit.
    pub step_limit: u16,
    /// Arena width.
    pub arena_width: f32,
    /// Arena height.
    pub arena_height: f32,
    /// Pursuer maximum speed.
    pub pursuer_speed: f32,
    /// Evader maximum speed.
    pub evader_speed: f32,
    /// Step length in seconds.
    pub dt: f32,
    /// Capture radius.
    pub capture_radius: f32,
    /// How agents start; `None` in files older than version 7, which did
    /// not record it.
    pub starts: Option<Starts>,
}

/// How agents start, as an actor file records it (version 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Starts {
    /// Where agents start.
    pub placement: Placement,
    /// Smallest distance between any two agents.
    pub min_separation: f32,
    /// Smallest distance between an evader and any pursuer.
    pub min_start_distance: f32,
    /// Agents' size against obstacles.
    pub agent_radius: f32,
}

impl Starts {
    /// The starts of `params`.
    #[must_use]
    pub fn of(params: &ScenarioParams) -> Self {
        Self {
            placement: params.placement,
            min_separation: params.min_separation,
            min_start_distance: params.min_start_distance,
            agent_radius: params.agent_radius,
        }
    }

    pub(super) fn floats(&self) -> [f32; 5] {
        let (w, b) = match self.placement {
            Placement::Uniform => (0.0, 0.0),
            Placement::Ring {
                evader_half_width,
                pursuer_band,
            } => (evader_half_width, pursuer_band),
        };
        [
            w,
            b,
            self.min_separation,
            self.min_start_distance,
            self.agent_radius,
        ]
    }
}

impl ScenarioSummary {
    /// The summary of `scenario`, with its starts.
    #[must_use]
    pub fn of<S: Real, const N: usize>(scenario: &Scenario<S, N>) -> Self {
        let p = scenario.params();
        Self {
            evader: p.evader,
            step_limit: p.step_limit as u16,
            arena_width: p.arena_width,
            arena_height: p.arena_height,
            pursuer_speed: p.pursuer_speed,
            evader_speed: p.evader_speed,
            dt: p.dt,
            capture_radius: p.capture_radius,
            starts: Some(Starts::of(p)),
        }
    }

    /// The first value this summary records that `other` holds otherwise,
    /// by its name in [`ScenarioParams`]; starts are compared only when both
    /// record them.
    #[must_use]
    pub fn first_difference(&self, other: &Self) -> Option<&'static str> {
        let values = [
            ("evader", self.evader == other.evader),
            ("step_limit", self.step_limit == other.step_limit),
            ("arena_width", self.arena_width == other.arena_width),
            ("arena_height", self.arena_height == other.arena_height),
            ("pursuer_speed", self.pursuer_speed == other.pursuer_speed),
            ("evader_speed", self.evader_speed == other.evader_speed),
            ("dt", self.dt == other.dt),
            (
                "capture_radius",
                self.capture_radius == other.capture_radius,
            ),
        ];
        let starts = match (self.starts, other.starts) {
            (Some(a), Some(b)) => [
                ("placement", a.placement == b.placement),
                ("min_separation", a.min_separation == b.min_separation),
                (
                    "min_start_distance",
                    a.min_start_distance == b.min_start_distance,
                ),
                ("agent_radius", a.agent_radius == b.agent_radius),
            ],
            _ => [("", true); 4],
        };
        values
            .into_iter()
            .chain(starts)
            .find(|(_, same)| !same)
            .map(|(name, _)| name)
    }

    /// Half the arena's width and height: what the observation divides
    /// lengths by.
    #[must_use]
    pub fn half_extent(&self) -> crate::num::real::Vec2 {
        crate::num::real::Vec2::new(self.arena_width, self.arena_height) / 2.0
    }

    pub(super) fn floats(&self) -> [f32; 6] {
        [
            self.arena_width,
            self.arena_height,
            self.pursuer_speed,
            self.evader_speed,
            self.dt,
            self.capture_radius,
        ]
    }
}

/// What an actor file says about itself besides its layers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorMeta {
    /// The observation layout the actor reads.
    pub layout: ObservationLayout,
    /// The pursuer it was trained for; `None` when the team shares it (stored
    /// as 255, so `Some(255)` is not representable).
    pub agent: Option<u8>,
    /// The scenario it was trained in.
    pub scenario: ScenarioSummary,
    /// Identifier of the training run that made it.
    pub run_id: u64,
    /// What the network's output corrects.
    pub base: BasePolicy,
    /// How its weights started (recorded from version 5; older files read
    /// as [`Init::Scratch`], which is what their writers made).
    pub init: Init,
}

impl ActorMeta {
    /// The parameters of the obstacle-free scenario this file records: team
    /// sizes from the layout, the rest from the summary, the starts (when
    /// recorded: version 7) from theirs, other values at their defaults.
    /// Obstacles are not recorded, so an actor with obstacle slots needs its
    /// scenario from elsewhere.
    #[must_use]
    pub fn scenario_params(&self) -> ScenarioParams {
        let s = &self.scenario;
        let mut p = ScenarioParams::new(
            usize::from(self.layout.pursuers),
            usize::from(self.layout.evaders),
            s.evader,
        );
        p.step_limit = usize::from(s.step_limit);
        p.arena_width = s.arena_width;
        p.arena_height = s.arena_height;
        p.pursuer_speed = s.pursuer_speed;
        p.evader_speed = s.evader_speed;
        p.dt = s.dt;
        p.capture_radius = s.capture_radius;
        if let Some(starts) = s.starts {
            p.placement = starts.placement;
            p.min_separation = starts.min_separation;
            p.min_start_distance = starts.min_start_distance;
            p.agent_radius = starts.agent_radius;
        }
        p
    }
}

/// A malformed or unusable actor file.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ActorError {
    /// The blob is shorter than its header says.
    Truncated {
        /// Bytes the header implies.
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// The blob does not start with the actor magic.
    BadMagic,
    /// A format version this core does not read.
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
    },
    /// Bytes follow the checksum.
    TrailingBytes {
        /// Bytes the header implies.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// The checksum does not match the content: the file is corrupt.
    ChecksumMismatch {
        /// Checksum stored in the file.
        stored: u32,
        /// Checksum of the content.
        computed: u32,
    },
    /// A reserved byte is not zero.
    ReservedNotZero {
        /// Its offset.
        offset: usize,
    },
    /// The layer count is outside 1 to 16.
    LayerCount {
        /// Count in the file.
        count: usize,
    },
    /// An activation code is unknown.
    BadActivation {
        /// The layer.
        layer: usize,
        /// The code.
        code: u8,
    },
    /// A weight type this core cannot run.
    UnsupportedWeightType {
        /// The layer.
        layer: usize,
        /// The code.
        code: u8,
    },
    /// A layer's sizes are zero, too wide, or do not chain to the previous layer.
    LayerShape {
        /// The layer.
        layer: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// The layers' parameters do not add up to the declared byte count.
    ParameterBytes {
        /// Bytes declared in the header.
        declared: usize,
        /// Bytes the layer table implies.
        implied: usize,
    },
    /// A weight or bias is NaN or infinite.
    NonFiniteParameter {
        /// The layer.
        layer: usize,
    },
    /// The recorded observation layout is outside the core's limits.
    BadLayout,
    /// The actor was trained on observations this build no longer makes: an
    /// unknown layout version, or version 1 among obstacles (before routes).
    LayoutVersion {
        /// The version in the file.
        version: u8,
    },
    /// A version 3 file names a base policy this core does not know.
    BadBasePolicy {
        /// The code in the file.
        code: u8,
    },
    /// The byte that says how the weights started holds an unknown code.
    BadInit {
        /// The code in the file.
        code: u8,
    },
    /// The recorded scenario holds an unknown strategy, a step limit outside
    /// 1 to 512 or a non-finite value.
    BadScenario,
    /// The recorded pursuer index is not in the team (255 means any pursuer).
    BadAgent {
        /// The index in the file.
        agent: u8,
    },
    /// The first layer does not read an observation of the recorded layout.
    InputMismatch {
        /// Observation length of the layout.
        observation: usize,
        /// Inputs of the first layer.
        inputs: usize,
    },
    /// The last layer does not give the outputs the base policy reads (a
    /// 2-D velocity, or one score per evader for a target choice).
    OutputCount {
        /// Outputs of the last layer.
        outputs: usize,
        /// Outputs the base policy reads.
        expected: usize,
    },
    /// The actor was trained for another observation layout than the scenario's.
    LayoutMismatch {
        /// Layout of the scenario.
        scenario: ObservationLayout,
        /// Layout in the actor file.
        actor: ObservationLayout,
    },
    /// The actor was trained for another game: a value it records (evader
    /// strategy, step limit, arena, speeds, time step, capture radius or,
    /// from version 7, how agents start) differs from the scenario's
    /// ([`crate::Actor::check_game`]).
    OtherGame {
        /// The first value that differs, by its name in [`ScenarioParams`].
        field: &'static str,
    },
    /// The block that records how agents start is malformed: an unknown
    /// placement code or a value that is not finite.
    BadStarts,
    /// The output buffer is too small for the encoded actor.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
    /// An int8 layer's quantisation parameters cannot be right.
    BadQuantisation {
        /// The layer.
        layer: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

impl fmt::Display for ActorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, got } => {
                write!(
                    f,
                    "actor file truncated: {got} bytes, its header implies {needed}"
                )
            }
            Self::BadMagic => f.write_str("not a Corral actor file (bad magic)"),
            Self::UnsupportedVersion { found } => write!(
                f,
                "actor format version {found} is not supported (this core reads {ACTOR_FORMAT_VERSION} to {STARTS_FORMAT_VERSION})"
            ),
            Self::TrailingBytes { expected, got } => {
                write!(
                    f,
                    "actor file has {got} bytes, its header implies {expected}"
                )
            }
            Self::ChecksumMismatch { stored, computed } => write!(
                f,
                "actor file is corrupt: checksum {stored:#010x} stored, {computed:#010x} computed"
            ),
            Self::ReservedNotZero { offset } => {
                write!(
                    f,
                    "actor file: reserved byte at offset {offset} is not zero"
                )
            }
            Self::LayerCount { count } => {
                write!(f, "actor file: {count} layers, expected 1 to {MAX_LAYERS}")
            }
            Self::BadActivation { layer, code } => {
                write!(
                    f,
                    "actor file: layer {layer} has unknown activation code {code}"
                )
            }
            Self::UnsupportedWeightType { layer, code } => {
                write!(
                    f,
                    "actor file: layer {layer} has unsupported weight type {code}"
                )
            }
            Self::LayerShape { layer, reason } => write!(f, "actor file: layer {layer} {reason}"),
            Self::ParameterBytes { declared, implied } => write!(
                f,
                "actor file: header declares {declared} parameter bytes, the layers need {implied}"
            ),
            Self::NonFiniteParameter { layer } => {
                write!(
                    f,
                    "actor file: layer {layer} holds a NaN or infinite parameter"
                )
            }
            Self::BadLayout => {
                f.write_str("actor file: observation layout outside the core's limits")
            }
            Self::LayoutVersion { version } => write!(
                f,
                "actor file: trained on observation layout version {version}, which this build \
                 does not make for its game (version {} added routes round obstacles); train it \
                 again",
                ObservationLayout::VERSION
            ),
            Self::BadBasePolicy { code } => {
                write!(f, "actor file: unknown base policy code {code}")
            }
            Self::BadInit { code } => {
                write!(
                    f,
                    "actor file: unknown code {code} for how the weights started"
                )
            }
            Self::BadAgent { agent } => {
                write!(
                    f,
                    "actor file: trained for pursuer {agent}, which the team does not have"
                )
            }
            Self::BadScenario => f.write_str(
                "actor file: recorded scenario has an unknown strategy or non-finite value",
            ),
            Self::InputMismatch {
                observation,
                inputs,
            } => write!(
                f,
                "actor file: first layer reads {inputs} inputs, the observation has {observation}"
            ),
            Self::OutputCount { outputs, expected } => {
                write!(
                    f,
                    "actor file: last layer gives {outputs} outputs, its base policy reads {expected}"
                )
            }
            Self::OtherGame { field } => write!(
                f,
                "actor trained for another game: its `{field}` differs from the scenario's"
            ),
            Self::BadStarts => f.write_str(
                "actor file: the recorded starts hold an unknown placement or a non-finite value",
            ),
            Self::LayoutMismatch { scenario, actor } => write!(
                f,
                "actor trained for {}v{} with {} obstacle slots cannot run in a {}v{} scenario with {}",
                actor.pursuers,
                actor.evaders,
                actor.obstacle_slots,
                scenario.pursuers,
                scenario.evaders,
                scenario.obstacle_slots
            ),
            Self::BufferTooSmall { needed, got } => {
                write!(f, "actor needs {needed} bytes, the buffer holds {got}")
            }
            Self::BadQuantisation { layer, reason } => {
                write!(f, "actor file: int8 layer {layer} {reason}")
            }
        }
    }
}

impl core::error::Error for ActorError {}

/// A parsed layer, borrowing its parameters from the blob.
#[derive(Clone, Copy, Debug)]
pub struct LayerView<'a> {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Nonlinearity after the layer.
    pub activation: Activation,
    /// Storage of the parameters.
    pub weight_type: WeightType,
    /// The raw parameter bytes (see the module table).
    pub params: &'a [u8],
}

pub(super) fn read_f32(bytes: &[u8], index: usize) -> f32 {
    f32::from_bits(u32_at(bytes, index * 4))
}

// The byte readers give 0 past the end instead of panicking: the parser
// checks every length before it reads, and inference (which reads tensors
// and channels through these) runs on the firmware's step path, where no
// panic may be reachable.
pub(super) fn u16_at(b: &[u8], at: usize) -> u16 {
    b.get(at..)
        .and_then(|v| v.first_chunk::<2>())
        .map_or(0, |v| u16::from_le_bytes(*v))
}

pub(super) fn u32_at(b: &[u8], at: usize) -> u32 {
    b.get(at..)
        .and_then(|v| v.first_chunk::<4>())
        .map_or(0, |v| u32::from_le_bytes(*v))
}

/// The weight type every layer of a file of this version has: fixed by
/// versions 1 and 2, the first layer's entry in version 3 (whose table must
/// hold at least one entry). `None` for an unknown version or type.
pub(super) fn weight_type_of(blob: &[u8], version: u16) -> Option<WeightType> {
    match version {
        ACTOR_FORMAT_VERSION => Some(WeightType::F32),
        INT8_ACTOR_FORMAT_VERSION => Some(WeightType::Int8),
        BASE_POLICY_FORMAT_VERSION => {
            WeightType::from_code(*blob.get(HEADER + 5)?).filter(|w| *w != WeightType::Wide)
        }
        WIDE_ACTOR_FORMAT_VERSION => Some(WeightType::Wide),
        INIT_FORMAT_VERSION | TARGET_CHOICE_FORMAT_VERSION | STARTS_FORMAT_VERSION => {
            WeightType::from_code(*blob.get(HEADER + 5)?)
        }
        _ => None,
    }
}

/// The version a writer gives a file of this weight type, base policy,
/// start of the weights and record of the agents' starts: the oldest that
/// holds it.
pub(super) fn version_for(meta: &ActorMeta, weight_type: WeightType) -> u16 {
    let (base, init) = (meta.base, meta.init);
    match (base, weight_type) {
        _ if meta.scenario.starts.is_some() => STARTS_FORMAT_VERSION,
        (BasePolicy::TargetChoice, _) => TARGET_CHOICE_FORMAT_VERSION,
        _ if init == Init::Teacher => INIT_FORMAT_VERSION,
        (_, WeightType::Wide) => WIDE_ACTOR_FORMAT_VERSION,
        (BasePolicy::None, WeightType::F32) => ACTOR_FORMAT_VERSION,
        (BasePolicy::None, WeightType::Int8) => INT8_ACTOR_FORMAT_VERSION,
        (BasePolicy::Greedy, _) => BASE_POLICY_FORMAT_VERSION,
    }
}

/// Checks a blob's layers, given as (inputs, outputs, whether the parameter
/// counts match those sizes), before it is written: 1 to [`MAX_LAYERS`] of
/// them, none wider than [`MAX_WIDTH`]; `counts` names the parameters in the
/// error.
pub(super) fn check_layers(
    shapes: impl ExactSizeIterator<Item = (usize, usize, bool)>,
    counts: &'static str,
) -> Result<(), ActorError> {
    let count = shapes.len();
    if !(1..=MAX_LAYERS).contains(&count) {
        return Err(ActorError::LayerCount { count });
    }
    for (layer, (inputs, outputs, fits)) in shapes.enumerate() {
        if inputs > MAX_WIDTH || outputs > MAX_WIDTH {
            return Err(ActorError::LayerShape {
                layer,
                reason: "is wider than 1024",
            });
        }
        if !fits {
            return Err(ActorError::LayerShape {
                layer,
                reason: counts,
            });
        }
    }
    Ok(())
}

/// Bytes a file of `meta` with `layers` layers of `params` parameter bytes
/// takes: header, layer table, parameters, the starts' block when `meta`
/// records them, checksum.
pub(super) fn file_len(meta: &ActorMeta, layers: usize, params: usize) -> usize {
    let starts = if meta.scenario.starts.is_some() {
        STARTS
    } else {
        0
    };
    (HEADER + LAYER_ENTRY * layers + starts + CRC).saturating_add(params)
}

/// Checks the buffer, zeroes it and writes the header of an actor blob of
/// `params` parameter bytes and, when `meta` records them, the agents'
/// starts after them; returns the blob.
pub(super) fn start_blob<'o>(
    meta: &ActorMeta,
    weight_type: WeightType,
    layers: usize,
    params: usize,
    out: &'o mut [u8],
) -> Result<&'o mut [u8], ActorError> {
    let total = file_len(meta, layers, params);
    if out.len() < total {
        return Err(ActorError::BufferTooSmall {
            needed: total,
            got: out.len(),
        });
    }
    let out = &mut out[..total];
    out.fill(0);
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&version_for(meta, weight_type).to_le_bytes());
    out[6..8].copy_from_slice(&(layers as u16).to_le_bytes());
    out[8] = meta.layout.version();
    out[9] = meta.layout.pursuers;
    out[10] = meta.layout.evaders;
    out[11] = meta.layout.obstacle_slots;
    out[12] = meta.agent.unwrap_or(ANY_AGENT);
    out[13] = match meta.scenario.evader {
        EvaderKind::Nonlinear => 0,
        EvaderKind::Greedy => 1,
    };
    out[14..16].copy_from_slice(&meta.scenario.step_limit.to_le_bytes());
    for (k, v) in meta.scenario.floats().iter().enumerate() {
        out[16 + 4 * k..20 + 4 * k].copy_from_slice(&v.to_le_bytes());
    }
    out[40..48].copy_from_slice(&meta.run_id.to_le_bytes());
    out[48..52].copy_from_slice(&(params as u32).to_le_bytes());
    out[52] = meta.base as u8;
    out[53] = meta.init as u8;
    if let Some(starts) = meta.scenario.starts {
        let at = total - CRC - STARTS;
        out[at] = match starts.placement {
            Placement::Uniform => 0,
            Placement::Ring { .. } => 1,
        };
        for (k, v) in starts.floats().iter().enumerate() {
            out[at + 4 + 4 * k..at + 8 + 4 * k].copy_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// The starts' block of a version 7 file, `block` its [`STARTS`] bytes.
pub(super) fn read_starts(block: &[u8]) -> Result<Starts, ActorError> {
    if block.get(1..4).is_none_or(|r| r.iter().any(|b| *b != 0)) {
        return Err(ActorError::BadStarts);
    }
    let f = |k: usize| f32::from_bits(u32_at(block, 4 + 4 * k));
    let placement = match block.first() {
        Some(0) if f(0) == 0.0 && f(1) == 0.0 => Placement::Uniform,
        Some(1) => Placement::Ring {
            evader_half_width: f(0),
            pursuer_band: f(1),
        },
        _ => return Err(ActorError::BadStarts),
    };
    let starts = Starts {
        placement,
        min_separation: f(2),
        min_start_distance: f(3),
        agent_radius: f(4),
    };
    if starts.floats().iter().all(|v| v.is_finite()) {
        Ok(starts)
    } else {
        Err(ActorError::BadStarts)
    }
}

pub(super) fn write_layer_entry(
    out: &mut [u8],
    k: usize,
    inputs: usize,
    outputs: usize,
    activation: Activation,
    weight_type: WeightType,
) {
    let e = HEADER + LAYER_ENTRY * k;
    out[e..e + 2].copy_from_slice(&(inputs as u16).to_le_bytes());
    out[e + 2..e + 4].copy_from_slice(&(outputs as u16).to_le_bytes());
    out[e + 4] = activation as u8;
    out[e + 5] = weight_type as u8;
}
