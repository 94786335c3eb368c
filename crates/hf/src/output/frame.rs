//! The physics-independent frame model: a [`Frame`] is a time stamp plus named [`Group`]s, each a
//! set of named 1-D or 2-D [`Array`]s with one row count. A [`Topology`] tells the XDMF writer how
//! a group is drawn (points, line segments or triangles over another group's vertices). The
//! simulation fills frames from its own state; this layer only stores them.

use std::collections::BTreeMap;

use super::error::{OutputError, Result};

/// Element type of an [`Array`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dtype {
    /// IEEE-754 double (stored as HDF5 native little-endian `f64`).
    F64,
    /// Signed 64-bit integer (indices, counters).
    I64,
    /// Unsigned 32-bit integer (indices).
    U32,
    /// Unsigned byte (flags).
    U8,
}

impl Dtype {
    /// Short name used in the docs and in `porefrac info` ("f64", "i64", "u32", "u8").
    pub fn name(self) -> &'static str {
        match self {
            Dtype::F64 => "f64",
            Dtype::I64 => "i64",
            Dtype::U32 => "u32",
            Dtype::U8 => "u8",
        }
    }

    /// XDMF `NumberType` and `Precision` (bytes) of this type.
    pub fn xdmf(self) -> (&'static str, usize) {
        match self {
            Dtype::F64 => ("Float", 8),
            Dtype::I64 => ("Int", 8),
            Dtype::U32 => ("UInt", 4),
            Dtype::U8 => ("UChar", 1),
        }
    }

    /// Whether values of this type can index vertices (connectivity).
    pub fn is_integer(self) -> bool {
        !matches!(self, Dtype::F64)
    }
}

/// The values of an [`Array`], row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum ArrayData {
    /// `f64` values.
    F64(Vec<f64>),
    /// `i64` values.
    I64(Vec<i64>),
    /// `u32` values.
    U32(Vec<u32>),
    /// `u8` values.
    U8(Vec<u8>),
}

impl ArrayData {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            ArrayData::F64(v) => v.len(),
            ArrayData::I64(v) => v.len(),
            ArrayData::U32(v) => v.len(),
            ArrayData::U8(v) => v.len(),
        }
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Element type.
    pub fn dtype(&self) -> Dtype {
        match self {
            ArrayData::F64(_) => Dtype::F64,
            ArrayData::I64(_) => Dtype::I64,
            ArrayData::U32(_) => Dtype::U32,
            ArrayData::U8(_) => Dtype::U8,
        }
    }

    /// The values as `i64` if the type is an integer type (for index checks).
    fn as_indices(&self) -> Option<Vec<i64>> {
        match self {
            ArrayData::F64(_) => None,
            ArrayData::I64(v) => Some(v.clone()),
            ArrayData::U32(v) => Some(v.iter().map(|&x| i64::from(x)).collect()),
            ArrayData::U8(v) => Some(v.iter().map(|&x| i64::from(x)).collect()),
        }
    }
}

/// A Rust scalar type that an [`Array`] can hold.
pub trait Element: Copy + sealed::Sealed {
    /// Wraps a vector of this type.
    fn wrap(v: Vec<Self>) -> ArrayData;
    /// Borrows the values if `data` holds this type.
    fn unwrap(data: &ArrayData) -> Option<&[Self]>;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for i64 {}
    impl Sealed for u32 {}
    impl Sealed for u8 {}
}

macro_rules! element {
    ($t:ty, $v:ident) => {
        impl Element for $t {
            fn wrap(v: Vec<Self>) -> ArrayData {
                ArrayData::$v(v)
            }
            fn unwrap(data: &ArrayData) -> Option<&[Self]> {
                match data {
                    ArrayData::$v(v) => Some(v),
                    _ => None,
                }
            }
        }
    };
}
element!(f64, F64);
element!(i64, I64);
element!(u32, U32);
element!(u8, U8);

/// A 1-D array of `rows` values or a 2-D array of `rows × cols` values (row-major), e.g.
/// positions (n×2, m), triangles (n×3 vertex indices), pairs (n×2 indices).
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    data: ArrayData,
    /// `None` for 1-D, `Some(cols)` for 2-D.
    cols: Option<usize>,
}

impl Array {
    /// A 1-D array.
    pub fn from_vec<T: Element>(values: Vec<T>) -> Self {
        Self {
            data: T::wrap(values),
            cols: None,
        }
    }

    /// A 2-D array from fixed-width rows, e.g. `&[[x, y]; n]`.
    pub fn from_rows<T: Element, const N: usize>(rows: &[[T; N]]) -> Self {
        let flat: Vec<T> = rows.iter().flat_map(|r| r.iter().copied()).collect();
        Self {
            data: T::wrap(flat),
            cols: Some(N),
        }
    }

    /// A 2-D array from row-major flat values and a column count.
    pub fn from_flat<T: Element>(values: Vec<T>, cols: usize) -> Result<Self> {
        Self::from_data(T::wrap(values), Some(cols))
    }

    /// An array from already-typed data; `cols = None` is 1-D.
    pub fn from_data(data: ArrayData, cols: Option<usize>) -> Result<Self> {
        if let Some(c) = cols {
            if c == 0 || data.len() % c != 0 {
                return Err(OutputError::BadShape {
                    field: "(unnamed)".into(),
                    len: data.len(),
                    cols: c,
                });
            }
        }
        Ok(Self { data, cols })
    }

    /// Number of rows (the length for 1-D arrays).
    pub fn rows(&self) -> usize {
        match self.cols {
            None => self.data.len(),
            Some(c) => self.data.len() / c,
        }
    }

    /// Number of columns, `None` for 1-D arrays.
    pub fn cols(&self) -> Option<usize> {
        self.cols
    }

    /// HDF5 shape: `[rows]` or `[rows, cols]`.
    pub fn shape(&self) -> Vec<usize> {
        match self.cols {
            None => vec![self.rows()],
            Some(c) => vec![self.rows(), c],
        }
    }

    /// Element type.
    pub fn dtype(&self) -> Dtype {
        self.data.dtype()
    }

    /// The values.
    pub fn data(&self) -> &ArrayData {
        &self.data
    }

    /// The values as a slice of `T`, if the array holds `T`.
    pub fn values<T: Element>(&self) -> Option<&[T]> {
        T::unwrap(&self.data)
    }
}

/// Checks a name used as an HDF5 link and XDMF `Name`: non-empty, at most 64 bytes, ASCII
/// letters, digits, `_`, `-` and `.`, not starting with `.` (no `/`, which HDF5 would read as a
/// path, and nothing XML would need escaped).
pub(crate) fn check_name(what: &'static str, name: &str) -> Result<()> {
    let bad = |reason| {
        Err(OutputError::InvalidName {
            what,
            name: name.to_string(),
            reason,
        })
    };
    if name.is_empty() {
        return bad("empty");
    }
    if name.len() > 64 {
        return bad("longer than 64 bytes");
    }
    if name.starts_with('.') {
        return bad("starts with '.'");
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
    {
        return bad("only ASCII letters, digits, '_', '-' and '.' are allowed");
    }
    Ok(())
}

/// How a group is drawn in ParaView (XDMF topology).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Topology {
    /// Not drawn (e.g. a vertex array other groups refer to, or plain per-item data).
    None,
    /// Each row is a point at `position` (f64, n×2, m); other fields are point data.
    Points {
        /// Name of the n×2 position field of this group.
        position: String,
    },
    /// Each row is a segment; `connectivity` (integer, n×2) indexes rows of `vertices`'s
    /// `position` field; other fields are cell data (e.g. bonds between grain centres).
    Lines {
        /// Group holding the vertex positions.
        vertices: String,
        /// Name of the n×2 position field in `vertices`.
        position: String,
        /// Name of the n×2 index field of this group.
        connectivity: String,
    },
    /// Each row is a triangle; `connectivity` (integer, n×3) indexes rows of `vertices`'s
    /// `position` field; other fields are cell data (e.g. virtual pores, solid cells).
    Triangles {
        /// Group holding the vertex positions.
        vertices: String,
        /// Name of the n×2 position field in `vertices`.
        position: String,
        /// Name of the n×3 index field of this group.
        connectivity: String,
    },
}

impl Topology {
    /// Points at this group's field `position`.
    pub fn points(position: &str) -> Self {
        Topology::Points {
            position: position.into(),
        }
    }

    /// Segments: this group's `connectivity` (n×2) into `vertices`'s `position`.
    pub fn lines(vertices: &str, position: &str, connectivity: &str) -> Self {
        Topology::Lines {
            vertices: vertices.into(),
            position: position.into(),
            connectivity: connectivity.into(),
        }
    }

    /// Triangles: this group's `connectivity` (n×3) into `vertices`'s `position`.
    pub fn triangles(vertices: &str, position: &str, connectivity: &str) -> Self {
        Topology::Triangles {
            vertices: vertices.into(),
            position: position.into(),
            connectivity: connectivity.into(),
        }
    }

    /// Keyword stored in the HDF5 `topology` attribute.
    pub fn kind(&self) -> &'static str {
        match self {
            Topology::None => "none",
            Topology::Points { .. } => "points",
            Topology::Lines { .. } => "lines",
            Topology::Triangles { .. } => "triangles",
        }
    }

    /// Names of this group's fields that describe geometry rather than data.
    pub fn geometry_fields(&self) -> Vec<&str> {
        match self {
            Topology::None => vec![],
            Topology::Points { position } => vec![position],
            Topology::Lines { connectivity, .. } | Topology::Triangles { connectivity, .. } => {
                vec![connectivity]
            }
        }
    }
}

/// A named set of equally long arrays (one row per grain, bond, virtual pore, solid cell, …).
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    name: String,
    topology: Topology,
    rows: Option<usize>,
    fields: BTreeMap<String, Array>,
}

impl Group {
    /// An empty group; its row count is fixed by its first field.
    pub fn new(name: &str, topology: Topology) -> Result<Self> {
        check_name("group", name)?;
        Ok(Self {
            name: name.into(),
            topology,
            rows: None,
            fields: BTreeMap::new(),
        })
    }

    /// Adds a field; errors if the name is invalid or taken, or the row count differs.
    pub fn insert(&mut self, field: &str, array: Array) -> Result<()> {
        check_name("field", field)?;
        if self.fields.contains_key(field) {
            return Err(OutputError::Duplicate {
                what: "field",
                name: format!("{}/{}", self.name, field),
            });
        }
        if let Some(expected) = self.rows {
            if array.rows() != expected {
                return Err(OutputError::InconsistentRows {
                    group: self.name.clone(),
                    field: field.into(),
                    rows: array.rows(),
                    expected,
                });
            }
        }
        self.rows = Some(array.rows());
        self.fields.insert(field.into(), array);
        Ok(())
    }

    /// Builder form of [`Group::insert`].
    pub fn with(mut self, field: &str, array: Array) -> Result<Self> {
        self.insert(field, array)?;
        Ok(self)
    }

    /// The group's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// How the group is drawn.
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// Row count (0 for a group without fields).
    pub fn rows(&self) -> usize {
        self.rows.unwrap_or(0)
    }

    /// A field by name.
    pub fn get(&self, field: &str) -> Option<&Array> {
        self.fields.get(field)
    }

    /// Fields in name order.
    pub fn fields(&self) -> impl Iterator<Item = (&str, &Array)> {
        self.fields.iter().map(|(k, v)| (k.as_str(), v))
    }
}

/// One output instant: simulated time, step counter and the groups to store.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Simulated time (s).
    pub time_s: f64,
    /// Mechanical step counter at this instant.
    pub step: u64,
    groups: BTreeMap<String, Group>,
}

impl Frame {
    /// An empty frame.
    pub fn new(time_s: f64, step: u64) -> Self {
        Self {
            time_s,
            step,
            groups: BTreeMap::new(),
        }
    }

    /// Adds a group; errors if its name is taken.
    pub fn add_group(&mut self, group: Group) -> Result<()> {
        if self.groups.contains_key(group.name()) {
            return Err(OutputError::Duplicate {
                what: "group",
                name: group.name.clone(),
            });
        }
        self.groups.insert(group.name.clone(), group);
        Ok(())
    }

    /// Builder form of [`Frame::add_group`].
    pub fn with(mut self, group: Group) -> Result<Self> {
        self.add_group(group)?;
        Ok(self)
    }

    /// A group by name.
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.get(name)
    }

    /// Groups in name order.
    pub fn groups(&self) -> impl Iterator<Item = &Group> {
        self.groups.values()
    }

    /// Checks what the XDMF writer and ParaView rely on: finite, non-negative time; every
    /// topology's fields exist with the right type and width; connectivity indices lie in
    /// `0..rows` of the vertex group (an out-of-range index crashes ParaView's reader).
    pub fn validate(&self) -> Result<()> {
        if !self.time_s.is_finite() || self.time_s < 0.0 {
            return Err(OutputError::FrameOrder {
                step: self.step,
                time_s: self.time_s,
                reason: "time must be finite and >= 0".into(),
            });
        }
        for g in self.groups.values() {
            let err = |reason: String| OutputError::Topology {
                group: g.name.clone(),
                reason,
            };
            match &g.topology {
                Topology::None => {}
                Topology::Points { position } => check_position(g, position).map_err(err)?,
                Topology::Lines {
                    vertices,
                    position,
                    connectivity,
                }
                | Topology::Triangles {
                    vertices,
                    position,
                    connectivity,
                } => {
                    let width = if matches!(g.topology, Topology::Lines { .. }) {
                        2
                    } else {
                        3
                    };
                    let vg = self.groups.get(vertices).ok_or_else(|| {
                        err(format!("vertex group {vertices:?} is not in the frame"))
                    })?;
                    check_position(vg, position).map_err(err)?;
                    let conn = g.get(connectivity).ok_or_else(|| {
                        err(format!("connectivity field {connectivity:?} is missing"))
                    })?;
                    if conn.cols() != Some(width) || !conn.dtype().is_integer() {
                        return Err(err(format!(
                            "connectivity field {connectivity:?} must be integer n×{width}, is {} {:?}",
                            conn.dtype().name(),
                            conn.shape()
                        )));
                    }
                    let n = vg.rows() as i64;
                    if let Some(bad) = conn
                        .data()
                        .as_indices()
                        .unwrap_or_default()
                        .into_iter()
                        .find(|&i| i < 0 || i >= n)
                    {
                        return Err(err(format!(
                            "connectivity field {connectivity:?} holds index {bad}, vertex group {vertices:?} has {n} rows"
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Checks that `group` has an f64 n×2 field `position`.
fn check_position(group: &Group, position: &str) -> std::result::Result<(), String> {
    match group.get(position) {
        None => Err(format!(
            "position field {position:?} is missing from group {:?}",
            group.name
        )),
        Some(a) if a.dtype() == Dtype::F64 && a.cols() == Some(2) => Ok(()),
        Some(a) => Err(format!(
            "position field {:?}/{position:?} must be f64 n×2, is {} {:?}",
            group.name,
            a.dtype().name(),
            a.shape()
        )),
    }
}

/// One row of the scalar diagnostics time series (injected mass, balance errors, broken bonds,
/// remeshes, …), appended at every output.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticsRow {
    /// Simulated time (s).
    pub time_s: f64,
    /// Mechanical step counter.
    pub step: u64,
    values: BTreeMap<String, f64>,
}

impl DiagnosticsRow {
    /// An empty row.
    pub fn new(time_s: f64, step: u64) -> Self {
        Self {
            time_s,
            step,
            values: BTreeMap::new(),
        }
    }

    /// Sets a column; errors on an invalid or reserved name (`time_s`, `step`).
    pub fn set(&mut self, name: &str, value: f64) -> Result<&mut Self> {
        check_name("diagnostic", name)?;
        if name == "time_s" || name == "step" {
            return Err(OutputError::InvalidName {
                what: "diagnostic",
                name: name.into(),
                reason: "reserved for the time-series axis",
            });
        }
        self.values.insert(name.into(), value);
        Ok(self)
    }

    /// A column's value.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values.get(name).copied()
    }

    /// Columns in name order.
    pub fn values(&self) -> impl Iterator<Item = (&str, f64)> {
        self.values.iter().map(|(k, v)| (k.as_str(), *v))
    }

    /// Builds a row from its parts (used by the reader).
    pub(crate) fn from_parts(time_s: f64, step: u64, values: BTreeMap<String, f64>) -> Self {
        Self {
            time_s,
            step,
            values,
        }
    }
}
