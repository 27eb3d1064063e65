//! The study crate's error: a [`Kind`] that front ends map to their exit codes and exception
//! classes, a message, and the context it was found in (outermost first).
//!
//! The kinds follow the library's split ([`isac::Error::is_bad_input`]): bad input is the
//! user's to fix (a parameter, a report, a part file that does not belong), a numerical outcome
//! makes a requested computation impossible, an interruption is the caller's cancellation, and
//! everything else (a file that cannot be written, a broken invariant) is internal.

use std::fmt;

/// What kind of failure an [`Error`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A parameter, argument or experiment file the user gave is invalid.
    InvalidParameter,
    /// A measurement report is unusable.
    InvalidReport,
    /// Part files or results that cannot be merged: corrupt, truncated, forged, of other runs.
    Incompatible,
    /// A numerical outcome that makes the computation impossible (no feasible subset, a
    /// singular geometry, a work limit).
    Numerical,
    /// The caller cancelled the run.
    Interrupted,
    /// Anything else: I/O on the output side, a broken invariant.
    Internal,
}

impl Kind {
    /// True for the kinds caused by the user's input (the CLI exits with 2).
    pub fn is_bad_input(self) -> bool {
        matches!(self, Kind::InvalidParameter | Kind::InvalidReport | Kind::Incompatible)
    }
}

/// An error of the study machinery.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    kind: Kind,
    /// Outermost context first, the original message last.
    chain: Vec<String>,
}

/// Result alias of the study crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An error of `kind` with `message`.
    pub fn new(kind: Kind, message: impl fmt::Display) -> Self {
        Error { kind, chain: vec![message.to_string()] }
    }

    /// Bad input: an invalid parameter, argument or file.
    pub fn bad_input(message: impl fmt::Display) -> Self {
        Error::new(Kind::InvalidParameter, message)
    }

    /// An internal error.
    pub fn internal(message: impl fmt::Display) -> Self {
        Error::new(Kind::Internal, message)
    }

    /// Parts or results that cannot be merged.
    pub fn incompatible(message: impl fmt::Display) -> Self {
        Error::new(Kind::Incompatible, message)
    }

    /// The kind of failure.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// True when the user's input caused it.
    pub fn is_bad_input(&self) -> bool {
        self.kind.is_bad_input()
    }

    /// The same error with `context` in front of it.
    pub fn context(mut self, context: impl fmt::Display) -> Self {
        self.chain.insert(0, context.to_string());
        self
    }

    /// The same message, as another kind (e.g. an I/O error on a file the user named is bad
    /// input).
    pub fn with_kind(mut self, kind: Kind) -> Self {
        self.kind = kind;
        self
    }

    /// The context and message, outermost first.
    pub fn chain(&self) -> &[String] {
        &self.chain
    }
}

/// `{}` prints the outermost context; `{:#}` the whole chain joined by ": ".
impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if f.alternate() {
            write!(f, "{}", self.chain.join(": "))
        } else {
            write!(f, "{}", self.chain.first().map(String::as_str).unwrap_or(""))
        }
    }
}

impl std::error::Error for Error {}

impl From<isac::Error> for Error {
    fn from(e: isac::Error) -> Self {
        let kind = match &e {
            isac::Error::InvalidParameter { .. } => Kind::InvalidParameter,
            isac::Error::InvalidReport(_) => Kind::InvalidReport,
            isac::Error::Incompatible(_) => Kind::Incompatible,
            isac::Error::NoFeasibleSubset(_)
            | isac::Error::SingularGeometry(_)
            | isac::Error::LimitExceeded(_) => Kind::Numerical,
            isac::Error::Interrupted(_) => Kind::Interrupted,
            _ => Kind::Internal,
        };
        Error::new(kind, e)
    }
}

/// The errors of the crates the study machinery uses are internal unless a caller says
/// otherwise ([`Context::bad_input`], [`Error::with_kind`]).
macro_rules! internal_from {
    ($($source:ty),+ $(,)?) => {
        $(impl From<$source> for Error {
            fn from(e: $source) -> Self {
                Error::internal(e)
            }
        })+
    };
}

internal_from!(
    std::io::Error,
    serde_json::Error,
    postcard::Error,
    toml::ser::Error,
    rayon::ThreadPoolBuildError
);

/// Context for results, as `anyhow::Context` gives it, keeping the error's kind.
pub trait Context<T> {
    /// Puts `context` in front of the error.
    fn context(self, context: impl fmt::Display) -> Result<T>;
    /// Puts the context `f` computes in front of the error.
    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T>;
    /// Marks the error as the user's (bad input, [`Kind::InvalidParameter`]).
    fn bad_input(self) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl fmt::Display) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }

    fn with_context<C: fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }

    fn bad_input(self) -> Result<T> {
        self.map_err(|e| {
            let e = e.into();
            if e.is_bad_input() { e } else { e.with_kind(Kind::InvalidParameter) }
        })
    }
}

/// Returns early with a bad-input error (`bail!(…)`), or with an error of the given kind
/// (`bail!(Kind::Internal, …)`).
#[macro_export]
macro_rules! bail {
    (Kind::$kind:ident, $($arg:tt)+) => {
        return Err($crate::Error::new($crate::Kind::$kind, format!($($arg)+)))
    };
    ($($arg:tt)+) => {
        return Err($crate::Error::bad_input(format!($($arg)+)))
    };
}

/// A bad-input error from a format string (`err!(…)`), or an error of the given kind
/// (`err!(Kind::Internal, …)`).
#[macro_export]
macro_rules! err {
    (Kind::$kind:ident, $($arg:tt)+) => {
        $crate::Error::new($crate::Kind::$kind, format!($($arg)+))
    };
    ($($arg:tt)+) => {
        $crate::Error::bad_input(format!($($arg)+))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn context_keeps_the_kind_and_prints_the_chain() {
        let e: Result<()> = Err(Error::incompatible("bad checksum"));
        let e = e.context("in part.bin").unwrap_err();
        assert_eq!(e.kind(), Kind::Incompatible);
        assert_eq!(format!("{e}"), "in part.bin");
        assert_eq!(format!("{e:#}"), "in part.bin: bad checksum");
    }

    #[test]
    fn library_errors_keep_their_kind() {
        let lib = isac::Error::invalid("selection.k", 2, "must be >= 3");
        assert_eq!(Error::from(lib).kind(), Kind::InvalidParameter);
        let lib = isac::Error::SingularGeometry("collinear".into());
        assert!(!Error::from(lib).is_bad_input());
        let io: std::result::Result<(), std::io::Error> = Err(std::io::Error::other("disk full"));
        assert_eq!(io.bad_input().unwrap_err().kind(), Kind::InvalidParameter);
    }
}
