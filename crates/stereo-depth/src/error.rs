use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong in `stereo-depth`, each naming the file, key or image at fault.
#[derive(Debug, Error)]
pub enum DepthError {
    /// A parameter file could not be read.
    #[error("{}: {cause}", path.display())]
    Io { path: PathBuf, cause: std::io::Error },
    /// A parameter file is not valid TOML or has an unknown key / wrong type.
    #[error("{origin}: {message}")]
    ParamsSyntax { origin: String, message: String },
    /// A parameter file or `--set` names a key that is neither the toolkit's nor OpenCV's;
    /// `hint` names the closest key (": did you mean `block_size`?").
    #[error("unknown key `{key}` in {origin}{hint}")]
    UnknownKey {
        origin: String,
        key: String,
        hint: String,
    },
    /// A parameter has a value outside its allowed range.
    #[error("{origin}: `{key}` = {value} is not allowed: {rule}")]
    ParamValue {
        origin: String,
        key: String,
        value: String,
        rule: String,
    },
    /// `--preset NAME` does not name a shipped preset.
    #[error("unknown preset '{name}' (shipped presets: {known})")]
    UnknownPreset { name: String, known: String },
    /// The two images of a pair do not fit together or are not usable.
    #[error("{what}: {message}")]
    Input { what: String, message: String },
    /// A ground-truth or estimate file for `eval` is unusable.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// An OpenCV call or an image file failed.
    #[error(transparent)]
    Cv(#[from] stereo_cv::CvError),
}

impl DepthError {
    pub(crate) fn input(what: impl Into<String>, message: impl Into<String>) -> Self {
        DepthError::Input {
            what: what.into(),
            message: message.into(),
        }
    }

    pub(crate) fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        DepthError::File {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Attach a context to an OpenCV result, as a [`DepthError`].
pub(crate) trait CvResultExt<T> {
    fn ctx(self, what: &str) -> Result<T, DepthError>;
}

impl<T> CvResultExt<T> for Result<T, opencv::Error> {
    fn ctx(self, what: &str) -> Result<T, DepthError> {
        use stereo_cv::CvContext;
        self.cv_context(|| what.to_owned()).map_err(DepthError::from)
    }
}
