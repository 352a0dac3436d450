//! Line and marker charts, rendered to SVG strings and PNG bytes.
//!
//! Drawing is done by `plotters` on a coordinate system of this crate's own ([`Axis`]), so that
//! linear and logarithmic axes share one code path, log axes always get tick labels (also on a
//! range narrower than a decade, where plotters' own log scale shows none), and data outside
//! the plotted range is clipped instead of being drawn over the margins.

use std::ops::Range;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::error::ReportError;

/// DejaVu Sans (see `assets/fonts/LICENSE-DejaVu.txt`), so text renders without system fonts.
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The font family every text element of a chart uses; the embedded font is registered under it.
const FONT: &str = "sans-serif";

/// Okabe-Ito colour-blind-friendly palette, ordered for contrast on white (yellow last).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0x00, 0x72, 0xB2), // blue
    RGBColor(0xD5, 0x5E, 0x00), // vermillion
    RGBColor(0x00, 0x9E, 0x73), // bluish green
    RGBColor(0xCC, 0x79, 0xA7), // reddish purple
    RGBColor(0xE6, 0x9F, 0x00), // orange
    RGBColor(0x56, 0xB4, 0xE9), // sky blue
    RGBColor(0x00, 0x00, 0x00), // black
    RGBColor(0xF0, 0xE4, 0x42), // yellow
];

/// Smallest accepted image side, in pixels.
const MIN_SIDE: u32 = 64;
/// Largest accepted image side, in pixels.
const MAX_SIDE: u32 = 16_384;
/// Largest accepted PNG, in pixels (the RGB buffer is three bytes a pixel).
const MAX_PIXELS: u64 = 50_000_000;

/// Registers the embedded font with plotters once per process.
fn ensure_font() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()) {
        Ok(())
    } else {
        Err(ReportError::Draw("the embedded DejaVu Sans font could not be loaded".into()))
    }
}

/// How the points of a [`Series`] are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum SeriesStyle {
    /// A solid line through the points (in order). Isolated points are shown as small dots.
    #[default]
    Line,
    /// A filled circle at each point, no line.
    Markers,
    /// A solid line with a filled circle at each point.
    LineMarkers,
    /// A dashed line through the points. Isolated points are shown as small dots.
    Dashed,
}

/// One data series of a [`Chart`].
///
/// Points are drawn in the order given. A point that is not finite, or not positive on a log
/// axis, is skipped and breaks the line there.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text; an empty label gives no legend entry.
    pub label: String,
    /// The `(x, y)` data points.
    pub points: Vec<(f64, f64)>,
    /// How the points are drawn.
    pub style: SeriesStyle,
}

impl Series {
    fn with_style(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>, style: SeriesStyle) -> Self {
        Series { label: label.into(), points: points.into_iter().collect(), style }
    }

    /// A series drawn as a solid line ([`SeriesStyle::Line`]).
    pub fn line(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        Self::with_style(label, points, SeriesStyle::Line)
    }

    /// A series drawn as markers only ([`SeriesStyle::Markers`]).
    pub fn markers(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        Self::with_style(label, points, SeriesStyle::Markers)
    }

    /// A series drawn as a line with markers ([`SeriesStyle::LineMarkers`]).
    pub fn line_markers(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        Self::with_style(label, points, SeriesStyle::LineMarkers)
    }

    /// A series drawn as a dashed line ([`SeriesStyle::Dashed`]).
    pub fn dashed(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        Self::with_style(label, points, SeriesStyle::Dashed)
    }
}

/// A 2-D chart: title, axis labels, axis scales and ranges, and its series.
///
/// Series are coloured in order from the Okabe-Ito colour-blind-friendly palette (eight
/// colours, repeating after the eighth series).
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Caption drawn above the plot (and named in [`ReportError::NoData`]).
    pub title: String,
    /// Label of the horizontal axis.
    pub x_label: String,
    /// Label of the vertical axis.
    pub y_label: String,
    /// Logarithmic (base 10) horizontal axis.
    pub x_log: bool,
    /// Logarithmic (base 10) vertical axis.
    pub y_log: bool,
    /// Horizontal range; `None` takes it from the drawable data, padded (on a log axis from
    /// the positive data only). Bounds in either order; equal bounds are padded.
    pub x_range: Option<(f64, f64)>,
    /// Vertical range, as [`Chart::x_range`].
    pub y_range: Option<(f64, f64)>,
    /// The data series, drawn in order.
    pub series: Vec<Series>,
}

impl Chart {
    /// A chart with linear axes, automatic ranges and no series.
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_log: false,
            y_log: false,
            x_range: None,
            y_range: None,
            series: Vec::new(),
        }
    }

    /// Makes the horizontal axis logarithmic.
    #[must_use]
    pub fn log_x(mut self) -> Self {
        self.x_log = true;
        self
    }

    /// Makes the vertical axis logarithmic.
    #[must_use]
    pub fn log_y(mut self) -> Self {
        self.y_log = true;
        self
    }

    /// Appends a series.
    #[must_use]
    pub fn with_series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Fixes the vertical range to `lo..hi`.
    #[must_use]
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// Fixes the horizontal range to `lo..hi`.
    #[must_use]
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }
}

/// Renders `chart` as an SVG document of `width` x `height` pixels.
///
/// Text is emitted as SVG `<text>` (font family `sans-serif`), escaped. Sides must be between
/// 64 and 16384 pixels.
///
/// # Errors
/// [`ReportError::NoData`] when no point is drawable, [`ReportError::InvalidRange`] for an
/// unusable explicit range, [`ReportError::InvalidSize`] for a bad size, and
/// [`ReportError::Draw`] when plotters fails.
pub fn render_svg(chart: &Chart, width: u32, height: u32) -> Result<String, ReportError> {
    ensure_font()?;
    check_size(width, height)?;
    let plan = Plan::new(chart)?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
        draw(&root, chart, &plan)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

/// Renders `chart` as a PNG file (the encoded bytes) of `width` x `height` pixels, 8-bit RGB.
///
/// Text is rasterised with the embedded DejaVu Sans font. Sides must be between 64 and 16384
/// pixels and the image at most 50 megapixels.
///
/// # Errors
/// As [`render_svg`], plus [`ReportError::Encode`] when PNG encoding fails.
pub fn render_png(chart: &Chart, width: u32, height: u32) -> Result<Vec<u8>, ReportError> {
    ensure_font()?;
    check_size(width, height)?;
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(ReportError::InvalidSize(format!("{width}x{height} is over {MAX_PIXELS} pixels")));
    }
    let plan = Plan::new(chart)?;
    // Both sides are at most MAX_SIDE, so this cannot overflow.
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        draw(&root, chart, &plan)?;
        root.present().map_err(draw_err)?;
    }
    encode_png(&rgb, width, height)
}

fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, ReportError> {
    let enc_err = |e: png::EncodingError| ReportError::Encode(e.to_string());
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(enc_err)?;
    writer.write_image_data(rgb).map_err(enc_err)?;
    writer.finish().map_err(enc_err)?;
    Ok(out)
}

fn check_size(width: u32, height: u32) -> Result<(), ReportError> {
    let ok = |s: u32| (MIN_SIDE..=MAX_SIDE).contains(&s);
    if ok(width) && ok(height) {
        Ok(())
    } else {
        Err(ReportError::InvalidSize(format!("{width}x{height}: each side must be {MIN_SIDE} to {MAX_SIDE} pixels")))
    }
}

fn draw_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> ReportError {
    ReportError::Draw(e.to_string())
}

// ---------------------------------------------------------------------------------------------
// Axes

/// One axis of the chart: a range in data units (`lo < hi`, finite, positive when `log`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    /// Number of labelled ticks asked of the mesh; light grid lines subdivide these.
    labels: usize,
}

/// Lower and upper clamps of a log axis, in decades, so that `10^u` stays finite and positive.
const LOG_U_MIN: f64 = -320.0;
const LOG_U_MAX: f64 = 308.0;

impl Axis {
    /// Data value to the axis' internal linear coordinate.
    fn u_of(&self, v: f64) -> f64 {
        if self.log { v.log10() } else { v }
    }

    fn value_of_u(&self, u: f64) -> f64 {
        if self.log { 10f64.powf(u.clamp(LOG_U_MIN, LOG_U_MAX)) } else { u }
    }

    /// Position of `v` as a fraction of the axis (0 at `lo`, 1 at `hi`). Halves first, so that a
    /// range spanning most of `f64` does not overflow.
    fn fraction(&self, v: f64) -> f64 {
        let (a, b) = (self.u_of(self.lo), self.u_of(self.hi));
        let f = (self.u_of(v) * 0.5 - a * 0.5) / (b * 0.5 - a * 0.5);
        if f.is_finite() { f } else { 0.0 }
    }

    /// Inverse of [`Axis::fraction`] for `f` in about `0..=1`.
    fn value_at(&self, f: f64) -> f64 {
        let (a, b) = (self.u_of(self.lo), self.u_of(self.hi));
        self.value_of_u(a * (1.0 - f) + b * f)
    }

    fn ticks(&self, n: usize, light: bool) -> Vec<f64> {
        match (self.log, light) {
            (true, _) => log_ticks(self.lo, self.hi, n, self.labels, light),
            (false, false) => linear_ticks(self.lo, self.hi, n),
            (false, true) => linear_light_ticks(self.lo, self.hi, self.labels),
        }
    }
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let f = self.fraction(*value).clamp(-4.0, 5.0);
        let px = f64::from(limit.0) + f * (f64::from(limit.1) - f64::from(limit.0));
        px.round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        self.ticks(hint.max_num_points(), hint.weight().allow_light_points())
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(value: &f64) -> String {
        format_tick(*value)
    }

    fn format_ext(&self, value: &f64) -> String {
        format_tick(*value)
    }
}

/// Tick label: shortest round-trip decimal, scientific (`2e-5`) when tiny or huge.
fn format_tick(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        crate::fmt_sig(v, 1)
    } else if a == 0.0 {
        "0".to_string()
    } else if !(1e-3..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `mantissa * 10^exp`, correctly rounded (so that ticks print as `0.3`, not `0.30000000000000004`).
fn decimal(mantissa: i64, exp: i32) -> f64 {
    format!("{mantissa}e{exp}").parse().unwrap_or(f64::NAN)
}

/// A 1-2-5 step for about `n` ticks over `span`, as (mantissa, exponent).
fn nice_step(span: f64, n: usize) -> Option<(i64, i32)> {
    let raw = span / n.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return None;
    }
    let mut exp = raw.log10().floor() as i32;
    let m = raw / 10f64.powi(exp);
    let mantissa = if m <= 1.0 {
        1
    } else if m <= 2.0 {
        2
    } else if m <= 5.0 {
        5
    } else {
        exp += 1;
        1
    };
    Some((mantissa, exp))
}

/// The 1-2-5 step of [`linear_ticks`] for about `n` ticks over `lo..hi`.
fn linear_step(lo: f64, hi: f64, n: usize) -> Option<(i64, i32)> {
    // Try the span, then half the span for half the ticks: finite even when hi - lo overflows.
    nice_step(hi - lo, n).or_else(|| nice_step(hi * 0.5 - lo * 0.5, (n / 2).max(1)))
}

/// Multiples of a 1-2-5 step inside `lo..=hi`, at most about `n` of them.
fn linear_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    linear_step(lo, hi, n).map(|(m, e)| step_ticks(lo, hi, m, e, n)).unwrap_or_default()
}

/// Light grid lines: the labelled step of `labels` ticks divided by 5 (1, 5) or 4 (2).
fn linear_light_ticks(lo: f64, hi: f64, labels: usize) -> Vec<f64> {
    let Some((m, e)) = linear_step(lo, hi, labels) else {
        return Vec::new();
    };
    let (lm, le, parts) = match m {
        1 => (2, e - 1, 5),
        2 => (5, e - 1, 4),
        _ => (1, e, 5),
    };
    step_ticks(lo, hi, lm, le, labels * parts)
}

/// Multiples of `m * 10^e` inside `lo..=hi`; empty if there would be far more than `n`.
fn step_ticks(lo: f64, hi: f64, m: i64, e: i32, n: usize) -> Vec<f64> {
    let step = decimal(m, e);
    let (k0, k1) = ((lo / step).ceil(), (hi / step).floor());
    if !(k0.is_finite() && k1.is_finite()) || k1 < k0 || k1 - k0 > 2.0 * n.max(1) as f64 + 2.0 {
        return Vec::new();
    }
    let (k0, k1) = (k0 as i64, k1 as i64);
    (k0..=k1)
        .filter_map(|k| k.checked_mul(m))
        .map(|km| decimal(km, e))
        .filter(|v| v.is_finite() && *v >= lo && *v <= hi)
        .collect()
}

/// One candidate tick set of a log axis: the mantissas used in each kept decade, and which
/// decades are kept (every `stride`-th).
#[derive(Debug, Clone, Copy)]
struct LogTickSet {
    mantissas: &'static [i64],
    stride: i32,
}

/// Candidate log tick sets, sparsest first.
fn log_tick_sets() -> Vec<LogTickSet> {
    const ONE: &[i64] = &[1];
    let mut sets: Vec<LogTickSet> =
        [100, 50, 20, 10, 5, 3, 2, 1].into_iter().map(|stride| LogTickSet { mantissas: ONE, stride }).collect();
    sets.push(LogTickSet { mantissas: &[1, 2, 5], stride: 1 });
    sets.push(LogTickSet { mantissas: &[1, 2, 3, 4, 5, 6, 7, 8, 9], stride: 1 });
    sets
}

fn log_set_ticks(lo: f64, hi: f64, set: LogTickSet) -> Vec<f64> {
    let d0 = lo.log10().floor().clamp(-400.0, 400.0) as i32;
    let d1 = hi.log10().ceil().clamp(-400.0, 400.0) as i32;
    let mut out = Vec::new();
    for d in d0..=d1 {
        if d.rem_euclid(set.stride) != 0 {
            continue;
        }
        for &m in set.mantissas {
            let v = decimal(m, d);
            // Tolerance for lo/hi that are themselves (inexact) powers of ten.
            if v.is_finite() && v >= lo * (1.0 - 1e-12) && v <= hi * (1.0 + 1e-12) {
                out.push(v);
            }
        }
    }
    out
}

/// Ticks of a log axis: the densest candidate set with at most `n` ticks (and at least two),
/// or, for light grid lines, the densest finer set that fits. Falls back to linear
/// ticks on a range too narrow for any decade-based set.
fn log_ticks(lo: f64, hi: f64, n: usize, labels: usize, light: bool) -> Vec<f64> {
    let sets = log_tick_sets();
    let bold_n = if light { labels } else { n };
    let bold = sets.iter().rposition(|s| {
        let count = log_set_ticks(lo, hi, *s).len();
        count <= bold_n.max(2) && count >= 2
    });
    let Some(bold) = bold else {
        // Narrower than the 1-2-5 spacing (or so wide that every set has too many ticks).
        let sparse = log_set_ticks(lo, hi, sets[0]);
        if sparse.len() > bold_n.max(2) {
            return sparse;
        }
        return if light { linear_light_ticks(lo, hi, labels) } else { linear_ticks(lo, hi, n) };
    };
    if light {
        // The densest set finer than the labelled one that fits (1..9 a decade where possible).
        if let Some(ticks) = sets[bold + 1..].iter().rev().map(|s| log_set_ticks(lo, hi, *s)).find(|t| t.len() <= n) {
            return ticks;
        }
    }
    log_set_ticks(lo, hi, sets[bold])
}

// ---------------------------------------------------------------------------------------------
// Data preparation

/// Padded axis range in the axis' internal coordinate (`u`).
fn padded(lo_u: f64, hi_u: f64, log: bool) -> (f64, f64) {
    let span = hi_u - lo_u;
    let scale = lo_u.abs().max(hi_u.abs());
    let (lo, hi) = if span.is_finite() && span > scale * 1e-12 {
        (lo_u - 0.05 * span, hi_u + 0.05 * span)
    } else if span.is_finite() {
        // Degenerate (single value, or lo == hi): pad by half a decade, or 10 % (1 around 0).
        let pad = if log {
            0.5
        } else if scale > 0.0 {
            scale * 0.1
        } else {
            1.0
        };
        (lo_u - pad, hi_u + pad)
    } else {
        (lo_u, hi_u)
    };
    if log {
        (lo.clamp(LOG_U_MIN, LOG_U_MAX - 1.0), hi.clamp(LOG_U_MIN + 1.0, LOG_U_MAX))
    } else {
        (lo.clamp(-f64::MAX, f64::MAX), hi.clamp(-f64::MAX, f64::MAX))
    }
}

fn drawable(v: f64, log: bool) -> bool {
    v.is_finite() && (!log || v > 0.0)
}

/// Builds an axis from the explicit range, or from the drawable data values.
fn make_axis(
    title: &str,
    name: &str,
    explicit: Option<(f64, f64)>,
    data: impl Iterator<Item = f64>,
    log: bool,
    labels: usize,
) -> Result<Axis, ReportError> {
    let u_of = |v: f64| if log { v.log10() } else { v };
    let (lo_u, hi_u) = match explicit {
        Some((a, b)) => {
            if !drawable(a, log) || !drawable(b, log) {
                let what = if log { "finite and positive (log axis)" } else { "finite" };
                return Err(ReportError::InvalidRange(format!(
                    "chart \"{title}\": {name} range ({a}, {b}) must be {what}"
                )));
            }
            let (a, b) = (a.min(b), a.max(b));
            let (ua, ub) = (u_of(a), u_of(b));
            if ub - ua > ua.abs().max(ub.abs()) * 1e-12 { (ua, ub) } else { padded(ua, ub, log) }
        }
        None => {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for v in data {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if lo > hi {
                return Err(ReportError::NoData(title.to_string()));
            }
            padded(u_of(lo), u_of(hi), log)
        }
    };
    let from_u = |u: f64| if log { 10f64.powf(u) } else { u };
    let (lo, hi) = (from_u(lo_u), from_u(hi_u));
    if !(lo < hi && lo.is_finite() && hi.is_finite()) {
        // Only reachable at the extremes of f64; widen minimally rather than fail.
        let lo = if lo.is_finite() { lo } else { -f64::MAX };
        let hi = if hi > lo && hi.is_finite() { hi } else { lo + lo.abs().max(1.0) };
        if !(lo < hi && hi.is_finite()) {
            return Err(ReportError::InvalidRange(format!("chart \"{title}\": cannot build a {name} range")));
        }
        return Ok(Axis { lo, hi, log, labels });
    }
    Ok(Axis { lo, hi, log, labels })
}

/// What is drawn for one series, in data coordinates, already clipped to the axes.
#[derive(Debug, Default)]
struct SeriesPlan {
    /// Polylines (two or more points each).
    lines: Vec<Vec<(f64, f64)>>,
    /// Marker positions (all points inside the plot, for the marker styles).
    markers: Vec<(f64, f64)>,
    /// Isolated points of line styles, drawn as small dots.
    dots: Vec<(f64, f64)>,
}

/// The axes and clipped geometry of a chart.
#[derive(Debug)]
struct Plan {
    x: Axis,
    y: Axis,
    series: Vec<SeriesPlan>,
}

/// Normalised coordinates beyond this are clamped before clipping (keeps the arithmetic
/// finite; the direction error is far below a pixel).
const FAR: f64 = 1e9;

impl Plan {
    fn new(chart: &Chart) -> Result<Self, ReportError> {
        let (xl, yl) = (chart.x_log, chart.y_log);
        let ok = |p: &(f64, f64)| drawable(p.0, xl) && drawable(p.1, yl);
        let points = || chart.series.iter().flat_map(|s| s.points.iter()).filter(|p| ok(p));
        if points().next().is_none() {
            return Err(ReportError::NoData(chart.title.clone()));
        }
        let x = make_axis(&chart.title, "x", chart.x_range, points().map(|p| p.0), xl, 8)?;
        let y = make_axis(&chart.title, "y", chart.y_range, points().map(|p| p.1), yl, 8)?;

        let norm = |p: &(f64, f64)| (x.fraction(p.0).clamp(-FAR, FAR), y.fraction(p.1).clamp(-FAR, FAR));
        let back = |q: (f64, f64)| (x.value_at(q.0.clamp(0.0, 1.0)), y.value_at(q.1.clamp(0.0, 1.0)));
        let inside = |q: (f64, f64)| (-1e-9..=1.0 + 1e-9).contains(&q.0) && (-1e-9..=1.0 + 1e-9).contains(&q.1);

        let mut series = Vec::with_capacity(chart.series.len());
        for s in &chart.series {
            let mut plan = SeriesPlan::default();
            let with_line = matches!(s.style, SeriesStyle::Line | SeriesStyle::LineMarkers | SeriesStyle::Dashed);
            let with_markers = matches!(s.style, SeriesStyle::Markers | SeriesStyle::LineMarkers);
            // Runs of consecutive drawable points, in normalised coordinates.
            for run in s.points.split(|p| !ok(p)).filter(|r| !r.is_empty()) {
                let run: Vec<(f64, f64)> = run.iter().map(norm).collect();
                if with_markers {
                    plan.markers.extend(run.iter().copied().filter(|q| inside(*q)).map(back));
                }
                if with_line {
                    if run.len() == 1 {
                        if inside(run[0]) && !with_markers {
                            plan.dots.push(back(run[0]));
                        }
                    } else {
                        for piece in clip_polyline(&run) {
                            plan.lines.push(piece.into_iter().map(back).collect());
                        }
                    }
                }
            }
            series.push(plan);
        }
        Ok(Plan { x, y, series })
    }
}

/// Liang-Barsky clipping of segment `p0`-`p1` to the unit square; returns the parameters
/// `(t0, t1)` of the visible part.
fn clip_segment(p0: (f64, f64), p1: (f64, f64)) -> Option<(f64, f64)> {
    let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, p0.0), (dx, 1.0 - p0.0), (-dy, p0.1), (dy, 1.0 - p0.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                if r > t1 {
                    return None;
                }
                t0 = t0.max(r);
            } else {
                if r < t0 {
                    return None;
                }
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Clips a polyline (normalised coordinates) to the unit square; returns the visible pieces.
fn clip_polyline(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let lerp = |a: (f64, f64), b: (f64, f64), t: f64| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
    let mut pieces = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let mut open = false; // the last segment ended inside, so `current` continues
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        match clip_segment(a, b) {
            Some((t0, t1)) => {
                let (s, e) = (lerp(a, b, t0), lerp(a, b, t1));
                if !(open && t0 == 0.0) {
                    if current.len() >= 2 {
                        pieces.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    current.push(s);
                }
                current.push(e);
                open = t1 == 1.0;
            }
            None => open = false,
        }
    }
    if current.len() >= 2 {
        pieces.push(current);
    }
    pieces
}

// ---------------------------------------------------------------------------------------------
// Drawing

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart, plan: &Plan) -> Result<(), ReportError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (w, h) = root.dim_in_pixel();
    let base = w.min(h);
    let label_px = (base / 36).clamp(10, 16);
    let desc_px = label_px + 2;
    let title_px = (base / 22).clamp(12, 24);

    let mut builder = ChartBuilder::on(root);
    builder
        .margin((base / 40).clamp(4, 16))
        .x_label_area_size(label_px * 2 + desc_px + 8)
        .y_label_area_size(label_px * 4 + desc_px + 8);
    if !chart.title.is_empty() {
        builder.caption(&chart.title, (FONT, title_px));
    }
    let x = Axis { labels: ((w / 110) as usize).clamp(3, 10), ..plan.x };
    let y = Axis { labels: ((h / 60) as usize).clamp(3, 10), ..plan.y };
    let (nx, ny) = (x.labels, y.labels);
    let mut cc = builder.build_cartesian_2d(x, y).map_err(draw_err)?;

    cc.configure_mesh()
        .x_labels(nx)
        .y_labels(ny)
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .label_style((FONT, label_px))
        .axis_desc_style((FONT, desc_px))
        .bold_line_style(BLACK.mix(0.18))
        .light_line_style(BLACK.mix(0.06))
        .draw()
        .map_err(draw_err)?;

    let marker_r = (base / 160).clamp(2, 5) as i32;
    let stroke = (base / 250).clamp(1, 3);
    let dash = (stroke as i32 * 4, stroke as i32 * 3);
    let mut any_label = false;
    for (i, (series, sp)) in chart.series.iter().zip(&plan.series).enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let line = color.stroke_width(stroke);
        let fill = color.filled();
        match series.style {
            SeriesStyle::Dashed => {
                cc.draw_series(sp.lines.iter().map(|p| DashedPathElement::new(p.clone(), dash.0, dash.1, line)))
                    .map_err(draw_err)?;
            }
            _ => {
                cc.draw_series(sp.lines.iter().map(|p| PathElement::new(p.clone(), line))).map_err(draw_err)?;
            }
        }
        cc.draw_series(sp.dots.iter().map(|&p| Circle::new(p, stroke + 1, fill))).map_err(draw_err)?;
        cc.draw_series(sp.markers.iter().map(|&p| Circle::new(p, marker_r, fill))).map_err(draw_err)?;

        if series.label.is_empty() {
            continue;
        }
        any_label = true;
        let anno = cc.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>()).map_err(draw_err)?;
        anno.label(series.label.as_str());
        match series.style {
            SeriesStyle::Line => {
                anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], line));
            }
            SeriesStyle::Dashed => {
                anno.legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 20, y)], dash.0, dash.1, line));
            }
            SeriesStyle::Markers => {
                anno.legend(move |(x, y)| Circle::new((x + 10, y), marker_r, fill));
            }
            SeriesStyle::LineMarkers => {
                anno.legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (20, 0)], line)
                        + Circle::new((10, 0), marker_r, fill)
                });
            }
        }
    }
    if any_label {
        cc.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, label_px))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_cover_decades_and_narrow_ranges() {
        assert_eq!(log_ticks(1e-3, 1e3, 8, 8, false), vec![1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3]);
        // Narrower than a decade: still labelled.
        let t = log_ticks(2.0, 5.0, 8, 8, false);
        assert!(t.len() >= 2, "{t:?}");
        assert!(t.iter().all(|v| (2.0..=5.0).contains(v)));
        // Many decades: a stride is used.
        let t = log_ticks(1e-100, 1e100, 8, 8, false);
        assert!((2..=8).contains(&t.len()), "{t:?}");
        // Light lines subdivide a decade.
        let light = log_ticks(1.0, 100.0, 80, 8, true);
        assert!(light.contains(&2.0) && light.contains(&50.0), "{light:?}");
    }

    #[test]
    fn linear_ticks_are_clean() {
        let t = linear_ticks(0.0, 1.0, 5);
        assert_eq!(t, vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(format_tick(t[3]), "0.6");
        assert!(!linear_ticks(-f64::MAX, f64::MAX, 8).is_empty());
        assert_eq!(format_tick(2e-5), "2e-5");
        assert_eq!(format_tick(1e6), "1e6");
        assert_eq!(format_tick(1234.5), "1234.5");
    }

    #[test]
    fn polyline_clipping() {
        // Leaves and re-enters the square: two pieces.
        let pieces = clip_polyline(&[(0.1, 0.5), (0.5, 2.0), (0.9, 0.5)]);
        assert_eq!(pieces.len(), 2);
        // Entirely outside.
        assert!(clip_polyline(&[(2.0, 2.0), (3.0, 3.0)]).is_empty());
        // Crosses the square.
        let p = clip_polyline(&[(-1.0, 0.5), (2.0, 0.5)]);
        assert_eq!(p, vec![vec![(0.0, 0.5), (1.0, 0.5)]]);
    }

    #[test]
    fn degenerate_ranges_are_padded() {
        let a = make_axis("t", "x", Some((3.0, 3.0)), std::iter::empty(), false, 8).unwrap();
        assert!(a.lo < 3.0 && a.hi > 3.0);
        let a = make_axis("t", "x", None, [0.0].into_iter(), false, 8).unwrap();
        assert!(a.lo < 0.0 && a.hi > 0.0);
        let a = make_axis("t", "x", None, [10.0].into_iter(), true, 8).unwrap();
        assert!(a.lo < 10.0 && a.hi > 10.0 && a.lo > 0.0);
        let a = make_axis("t", "x", Some((5.0, 1.0)), std::iter::empty(), false, 8).unwrap();
        assert_eq!((a.lo, a.hi), (1.0, 5.0));
        assert!(matches!(
            make_axis("t", "x", Some((-1.0, 1.0)), std::iter::empty(), true, 8),
            Err(ReportError::InvalidRange(_))
        ));
    }
}
