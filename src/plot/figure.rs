//! What a figure shows, before any geometry: panels of lines and markers on a shared x
//! axis, with shaded x intervals, named vertical marks and horizontal references. The
//! builders in [`super::charts`] fill it; [`super::layout`] places it.

/// A colour as `#rrggbb`.
pub type Colour = &'static str;

/// Colours told apart on white and by most colour-blind readers (Okabe and Ito 2008,
/// without its yellow), then black and grey: at most this many lines share a panel.
pub const PALETTE: [Colour; 8] = [
    "#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000", "#888888",
];

/// A marker drawn at every point of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)] // The names are the shapes.
pub enum Marker {
    Circle,
    Square,
    TriangleUp,
    Diamond,
    TriangleDown,
    Cross,
}

impl Marker {
    /// One per palette colour, so that a line is told apart without its colour too.
    pub const CYCLE: [Marker; 6] = [
        Marker::Circle,
        Marker::Square,
        Marker::TriangleUp,
        Marker::Diamond,
        Marker::TriangleDown,
        Marker::Cross,
    ];
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// The line's and the markers' colour.
    pub colour: Colour,
    /// Markers at the points (for curves of a few runs; none on dense histories).
    pub marker: Option<Marker>,
    /// Whether the points are joined.
    pub line: bool,
    /// An SVG dash array (`"6 3"`), solid when `None`.
    pub dash: Option<&'static str>,
}

impl Style {
    /// The `i`-th line of a panel: its own colour, and its own marker when `markers`.
    pub fn nth(i: usize, markers: bool) -> Style {
        Style {
            colour: PALETTE[i % PALETTE.len()],
            marker: markers.then(|| Marker::CYCLE[i % Marker::CYCLE.len()]),
            line: true,
            dash: None,
        }
    }
}

/// One line (or set of markers) of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Its legend text.
    pub label: String,
    /// Points in data units; a non-finite value breaks the line there.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub style: Style,
}

/// A horizontal reference line (the lane limit, margin 0, probability 0.5), named in
/// the legend rather than over the data.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Its legend text (with its value).
    pub label: String,
    /// Its values: one line at each (`±limit` is two values, one entry).
    pub y: Vec<f64>,
}

/// An x interval shaded on every panel (the summary window).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Its legend text.
    pub label: String,
    /// Its start and end, in x data units.
    pub x: (f64, f64),
}

/// A named vertical mark on every panel (a pier or an abutment at its chainage); the
/// names are written above the top panels.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    /// The name written above the panels.
    pub name: String,
    /// Where, in x data units.
    pub x: f64,
}

/// One pair of axes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// A heading over the panel (the vehicle of a small multiple); none on a single panel.
    pub heading: Option<String>,
    /// The y-axis label, with its unit.
    pub y_label: String,
    /// Its lines, each in its own style.
    pub lines: Vec<Line>,
    /// Its horizontal reference lines.
    pub references: Vec<Reference>,
    /// Fixed y limits (a probability's 0 to 1); from the data when `None`.
    pub y_range: Option<(f64, f64)>,
    /// Whether the y range reaches 0 (displacements, margins).
    pub y_includes_zero: bool,
}

/// A whole figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// What it shows, of which earthquake and bridge: never a file name.
    pub title: String,
    /// The x-axis label, with its unit.
    pub x_label: String,
    /// Fixed x limits; from the data when `None`.
    pub x_range: Option<(f64, f64)>,
    /// Its panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row (1: stacked on a shared x axis).
    pub columns: usize,
    /// Whether the panels of a row of small multiples share their y range (so that they
    /// compare at a glance).
    pub shared_y: bool,
    /// Intervals shaded on every panel.
    pub bands: Vec<Band>,
    /// Named vertical marks on every panel.
    pub marks: Vec<Mark>,
}

impl Figure {
    /// The legend is one for the figure when every panel has the same lines (small
    /// multiples of the same kinds), one per panel otherwise.
    pub fn shared_legend(&self) -> bool {
        self.panels.len() > 1
            && self.panels.windows(2).all(|w| {
                let labels = |p: &Panel| -> Vec<(String, Style)> {
                    p.lines.iter().map(|l| (l.label.clone(), l.style)).collect()
                };
                let references = |p: &Panel| -> Vec<String> {
                    p.references.iter().map(|r| r.label.clone()).collect()
                };
                labels(&w[0]) == labels(&w[1]) && references(&w[0]) == references(&w[1])
            })
    }
}
