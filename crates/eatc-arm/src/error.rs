//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong loading a robot, configuring the environment or
/// answering a CLI query. Each variant names the file, element, field or value.
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    /// A file could not be read.
    #[error("cannot read `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The URDF text is not well-formed or misses a required element/attribute.
    #[error("malformed URDF{}: {message}", origin_suffix(.origin))]
    MalformedUrdf {
        /// File (or `None` for a string).
        origin: Option<PathBuf>,
        /// The parser's message.
        message: String,
    },
    /// Two links or two joints share a name.
    #[error("URDF: duplicate {element} name `{name}`")]
    DuplicateName {
        /// `link` or `joint`.
        element: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a parent link that does not exist.
    #[error("URDF: joint `{joint}` has parent link `{parent}`, which does not exist")]
    MissingParent {
        /// The joint.
        joint: String,
        /// The missing link.
        parent: String,
    },
    /// A joint names a child link that does not exist.
    #[error("URDF: joint `{joint}` has child link `{child}`, which does not exist")]
    MissingChild {
        /// The joint.
        joint: String,
        /// The missing link.
        child: String,
    },
    /// The joints form a loop (a link with two parent joints, or a cycle).
    #[error("URDF: kinematic loop at link `{link}`: {detail}")]
    Loop {
        /// A link on the loop.
        link: String,
        /// What was found.
        detail: String,
    },
    /// The requested tip link does not exist.
    #[error("URDF: unknown tip link `{tip}` (links: {available})")]
    UnknownTip {
        /// The requested tip.
        tip: String,
        /// Comma-separated link names.
        available: String,
    },
    /// No `--tip` was given and the robot has several leaf links (a branched
    /// tree, or a second chain not connected to the first).
    #[error("URDF: robot `{robot}` has {} leaf links that could be the tip: {candidates}; name one with --tip", .count)]
    AmbiguousTip {
        /// Robot name.
        robot: String,
        /// How many.
        count: usize,
        /// Comma-separated leaf link names.
        candidates: String,
    },
    /// The chain to the tip has no movable joint (IK has nothing to move).
    #[error("URDF: the chain from `{root}` to tip `{tip}` has no movable joint (only fixed joints or none); inverse kinematics needs at least one")]
    NoJoints {
        /// The chain's root link.
        root: String,
        /// The chain's tip link.
        tip: String,
    },
    /// The robot has no links.
    #[error("URDF: robot `{robot}` has no links")]
    NoLinks {
        /// Robot name.
        robot: String,
    },
    /// A joint on the chain has a type this loader does not support.
    #[error("URDF: joint `{joint}` has unsupported type `{kind}` (supported: revolute, continuous, prismatic, fixed)")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A numeric field has an invalid value.
    #[error("URDF: {element} `{name}`: invalid {field} = {value}")]
    BadValue {
        /// `joint` or `link`.
        element: &'static str,
        /// Element name.
        name: String,
        /// The field (`origin xyz`, `axis`, `limit`, ...).
        field: &'static str,
        /// The offending value, printed.
        value: String,
    },
    /// Collision with a mesh element was requested under [`MeshPolicy::Error`](crate::MeshPolicy::Error).
    #[error("URDF: link `{link}` has mesh collision geometry `{filename}`; meshes are not supported (use MeshPolicy::Ignore to skip them)")]
    MeshCollision {
        /// The link.
        link: String,
        /// The mesh file.
        filename: String,
    },
    /// A joint vector of the wrong length.
    #[error("expected {expected} joint values for chain `{chain}`, got {got}")]
    DofMismatch {
        /// The chain's tip link.
        chain: String,
        /// Degrees of freedom of the chain.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A CLI argument could not be parsed.
    #[error("cannot parse {what} from `{text}`: {reason}")]
    Parse {
        /// What was expected (`joints`, `target`).
        what: &'static str,
        /// The input.
        text: String,
        /// Why.
        reason: String,
    },
    /// A configuration field has an invalid value.
    #[error("arm config: invalid {field} = {value}: {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// The QP solver could not be set up.
    #[error("differential-IK QP setup failed: {0}")]
    Solver(String),
}

fn origin_suffix(origin: &Option<PathBuf>) -> String {
    match origin {
        Some(p) => format!(" `{}`", p.display()),
        None => String::new(),
    }
}
