//! Errors raised while loading or validating a robot model.

use thiserror::Error;

/// Everything that can be wrong with a robot model: each variant says which
/// file, link, joint or field is at fault, in words a user can act on.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error("cannot read {path}: {reason}")]
    /// A file could not be read.
    Io {
        /// The file.
        path: String,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("{path}: not a valid URDF: {reason}")]
    /// The URDF does not parse.
    Urdf {
        /// The file.
        path: String,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("{path}: invalid biped description: {reason}")]
    /// The biped description is invalid.
    Description {
        /// The file.
        path: String,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("unknown model '{0}': it is neither a built-in model (rabbit, three-link) nor a file; give the path of its description (.toml) or URDF (--model on the command line, [model] name in a scenario; a gait written by `gait design --out` records it as model_file)")]
    /// Neither a built-in model nor a file.
    UnknownModel(String),
    #[error(
        "joint '{joint}' has type {kind}; only revolute, continuous and fixed joints are supported"
    )]
    /// A joint type other than revolute, continuous or fixed.
    UnsupportedJoint {
        /// The URDF joint.
        joint: String,
        /// Its type in the URDF.
        kind: String,
    },
    #[error("joint '{joint}' has axis {axis:?}, not parallel to the pivot axis {pivot_axis:?} of joint '{pivot}': a planar model needs every revolute axis along ±y (motion in the x–z plane)")]
    /// A revolute axis not parallel to the pivot's.
    NonParallelAxis {
        /// The URDF joint.
        joint: String,
        /// Its axis.
        axis: [f64; 3],
        /// The pivot joint.
        pivot: String,
        /// The pivot's axis.
        pivot_axis: [f64; 3],
    },
    #[error("joint '{joint}': {reason}")]
    /// A joint origin that leaves the plane.
    NonPlanar {
        /// The URDF joint.
        joint: String,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("the kinematic tree is not rooted at a single stance-foot pivot: {0}")]
    /// The tree is not rooted at one pivot joint.
    Root(String),
    #[error("link '{link}' has negative {what} ({value}); masses and inertias must be ≥ 0")]
    /// A negative mass or inertia.
    NegativeInertial {
        /// The URDF link.
        link: String,
        /// Which quantity.
        what: String,
        /// Its value.
        value: f64,
    },
    #[error("link '{link}': {what} is not a finite number")]
    /// A non-finite number.
    NotFinite {
        /// The URDF link.
        link: String,
        /// Which quantity.
        what: String,
    },
    #[error("total mass of the robot is {0} kg; it must be positive")]
    /// The robot has no mass.
    NonPositiveMass(f64),
    #[error("unknown frame '{name}' for {role}; frames are: {available}")]
    /// A frame name the model does not have.
    UnknownFrame {
        /// The name given.
        name: String,
        /// What the frame was to be.
        role: String,
        /// The frames there are, comma separated.
        available: String,
    },
    #[error("mirror pair [{a}, {b}]: {reason}")]
    /// A mirror pair that does not exist or does not match.
    Mirror {
        /// The first link of the pair.
        a: String,
        /// The second link of the pair.
        b: String,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("the mass matrix M(q) is singular at q = {q:?}{hint}")]
    /// M(q) is singular (a joint that moves nothing).
    SingularMass {
        /// The configuration, rad.
        q: Vec<f64>,
        /// What may cause it (possibly empty).
        hint: String,
    },
    #[error("the model has {0} joints; hzd-ndob supports planar bipeds with 2 to 7 joints")]
    /// A joint count outside 2..=7.
    UnsupportedSize(usize),
    #[error("{key}: '{link}' is not a link of the URDF; links are: {available}")]
    /// A description key names a link the URDF does not have.
    UnknownLink {
        /// The description key, e.g. `stance_foot.link`.
        key: String,
        /// The link named.
        link: String,
        /// The URDF's links.
        available: String,
    },
    #[error("cannot re-root the URDF at the stance contact: {0}")]
    /// A torso-rooted URDF that cannot be turned into the stance-phase tree.
    Reroot(String),
    #[error("transmission '{transmission}' names joint '{joint}', which is not a revolute joint of the URDF")]
    /// A `<transmission>` for a joint the model does not actuate.
    Transmission {
        /// The transmission's name.
        transmission: String,
        /// The joint it names.
        joint: String,
    },
    #[error("joint '{joint}': <limit effort=\"{value}\"> must be a positive number (0 or no <limit> for no limit)")]
    /// A NaN or negative effort limit.
    Effort {
        /// The joint.
        joint: String,
        /// The effort given.
        value: f64,
    },
    #[error("{path}: elements nested {depth} deep (more than {max}); a URDF is a few levels deep")]
    /// An XML file nested too deep to be a URDF (it would exhaust the parser's stack).
    TooDeep {
        /// The file.
        path: String,
        /// The depth reached.
        depth: usize,
        /// The limit.
        max: usize,
    },
    #[error("{0}")]
    /// Anything else, in words.
    Invalid(String),
}
