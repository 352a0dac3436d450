//! The error type of this crate.

/// Why a chart could not be rendered.
///
/// Bad points are not errors (they are skipped); only a chart that has nothing left to draw, a
/// range or image size that cannot be drawn, or a failure inside the drawing or PNG-encoding
/// libraries is.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum ReportError {
    /// No series of the chart has a single drawable point (finite, and positive on a log
    /// axis). Holds the chart title.
    #[error("chart \"{0}\" has no drawable data point (finite, and positive on log axes)")]
    NoData(String),
    /// An explicit axis range cannot be used: a bound is not finite, or is not positive on a
    /// log axis. Holds a description naming the chart and axis.
    #[error("invalid axis range: {0}")]
    InvalidRange(String),
    /// The requested image size is outside what the renderer accepts. Holds a description.
    #[error("invalid image size: {0}")]
    InvalidSize(String),
    /// The plotting library reported an error (including a font problem).
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The PNG encoder reported an error.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}
