//! Small typed helpers between [`Array`]s / strings / scalars and HDF5 datasets and attributes,
//! shared by the output writer, the checkpoint and the reader. Every error carries the file and
//! the object path.

use std::path::Path;

use hdf5::types::{FloatSize, IntSize, TypeDescriptor, VarLenUnicode};
use hdf5::{H5Type, Location};

use super::error::{h5err, OutputError, Result};
use super::frame::{Array, ArrayData, Dtype};

/// Full HDF5 path of `name` inside `loc` (for messages).
fn object(loc: &Location, name: &str) -> String {
    let base = loc.name();
    if base == "/" {
        format!("/{name}")
    } else {
        format!("{base}/{name}")
    }
}

/// Writes `array` as a new contiguous dataset `name` in `group` (shape `[n]` or `[n, k]`,
/// zero rows allowed).
pub(crate) fn write_array(
    file: &Path,
    group: &hdf5::Group,
    name: &str,
    array: &Array,
) -> Result<()> {
    let shape = array.shape();
    let res = match array.data() {
        ArrayData::F64(v) => write_typed(group, name, v, &shape),
        ArrayData::I64(v) => write_typed(group, name, v, &shape),
        ArrayData::U32(v) => write_typed(group, name, v, &shape),
        ArrayData::U8(v) => write_typed(group, name, v, &shape),
    };
    res.map_err(h5err(file, object(group, name)))
}

fn write_typed<T: H5Type>(
    group: &hdf5::Group,
    name: &str,
    v: &[T],
    shape: &[usize],
) -> hdf5::Result<()> {
    let ds = group
        .new_dataset::<T>()
        .shape(shape.to_vec())
        .create(name)?;
    // An empty selection needs no write (and HDF5 has nothing to transfer).
    if !v.is_empty() {
        ds.write_raw(v)?;
    }
    Ok(())
}

/// Reads dataset `name` of `group` back into an [`Array`] of its stored type; 1-D and 2-D only.
pub(crate) fn read_array(file: &Path, group: &hdf5::Group, name: &str) -> Result<Array> {
    let obj = object(group, name);
    let ds = group.dataset(name).map_err(h5err(file, obj.clone()))?;
    let shape = ds.shape();
    let desc = ds
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(h5err(file, obj.clone()))?;
    let data = match desc {
        TypeDescriptor::Float(FloatSize::U8) => {
            ArrayData::F64(ds.read_raw().map_err(h5err(file, obj.clone()))?)
        }
        TypeDescriptor::Integer(IntSize::U8) => {
            ArrayData::I64(ds.read_raw().map_err(h5err(file, obj.clone()))?)
        }
        TypeDescriptor::Unsigned(IntSize::U4) => {
            ArrayData::U32(ds.read_raw().map_err(h5err(file, obj.clone()))?)
        }
        TypeDescriptor::Unsigned(IntSize::U1) => {
            ArrayData::U8(ds.read_raw().map_err(h5err(file, obj.clone()))?)
        }
        other => {
            return Err(OutputError::Format {
                path: file.to_path_buf(),
                kind: "output",
                reason: format!("dataset {obj} has type {other}, expected f64, i64, u32 or u8"),
            })
        }
    };
    let cols = match shape.len() {
        1 => None,
        2 => Some(shape[1]),
        n => {
            return Err(OutputError::Format {
                path: file.to_path_buf(),
                kind: "output",
                reason: format!("dataset {obj} has {n} dimensions, expected 1 or 2"),
            })
        }
    };
    // A zero-column 2-D dataset cannot come from this writer.
    Array::from_data(data, cols).map_err(|_| OutputError::Format {
        path: file.to_path_buf(),
        kind: "output",
        reason: format!("dataset {obj} has shape {shape:?}"),
    })
}

/// Element type and shape of a frame dataset without reading it (for summaries).
pub(crate) fn dataset_meta(
    file: &Path,
    group: &hdf5::Group,
    name: &str,
) -> Result<(Dtype, Vec<usize>)> {
    let obj = object(group, name);
    let ds = group.dataset(name).map_err(h5err(file, obj.clone()))?;
    let desc = ds
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(h5err(file, obj.clone()))?;
    let dtype = match desc {
        TypeDescriptor::Float(FloatSize::U8) => Dtype::F64,
        TypeDescriptor::Integer(IntSize::U8) => Dtype::I64,
        TypeDescriptor::Unsigned(IntSize::U4) => Dtype::U32,
        TypeDescriptor::Unsigned(IntSize::U1) => Dtype::U8,
        other => {
            return Err(OutputError::Format {
                path: file.to_path_buf(),
                kind: "output",
                reason: format!("dataset {obj} has type {other}, expected f64, i64, u32 or u8"),
            })
        }
    };
    Ok((dtype, ds.shape()))
}

/// Writes a scalar attribute.
pub(crate) fn write_attr<T: H5Type>(
    file: &Path,
    loc: &Location,
    name: &str,
    value: &T,
) -> Result<()> {
    (|| -> hdf5::Result<()> {
        let a = loc.new_attr::<T>().shape(()).create(name)?;
        a.write_scalar(value)
    })()
    .map_err(h5err(file, format!("{} @{name}", loc.name())))
}

/// Reads a scalar attribute.
pub(crate) fn read_attr<T: H5Type>(file: &Path, loc: &Location, name: &str) -> Result<T> {
    loc.attr(name)
        .and_then(|a| a.read_scalar::<T>())
        .map_err(h5err(file, format!("{} @{name}", loc.name())))
}

/// Converts to an HDF5 variable-length UTF-8 string (fails only on an interior NUL).
fn vlen(file: &Path, what: &str, value: &str) -> Result<VarLenUnicode> {
    value
        .parse::<VarLenUnicode>()
        .map_err(|e| OutputError::Format {
            path: file.to_path_buf(),
            kind: "output",
            reason: format!("{what} cannot be stored as an HDF5 string: {e}"),
        })
}

/// Writes a scalar UTF-8 string attribute.
pub(crate) fn write_str_attr(file: &Path, loc: &Location, name: &str, value: &str) -> Result<()> {
    let v = vlen(file, name, value)?;
    write_attr(file, loc, name, &v)
}

/// Reads a scalar UTF-8 string attribute.
pub(crate) fn read_str_attr(file: &Path, loc: &Location, name: &str) -> Result<String> {
    Ok(read_attr::<VarLenUnicode>(file, loc, name)?
        .as_str()
        .to_string())
}

/// Writes a scalar UTF-8 string dataset (for long texts such as the scene file).
pub(crate) fn write_str_dataset(
    file: &Path,
    group: &hdf5::Group,
    name: &str,
    value: &str,
) -> Result<()> {
    let v = vlen(file, name, value)?;
    (|| -> hdf5::Result<()> {
        let ds = group
            .new_dataset::<VarLenUnicode>()
            .shape(())
            .create(name)?;
        ds.write_scalar(&v)
    })()
    .map_err(h5err(file, object(group, name)))
}

/// Reads a scalar UTF-8 string dataset.
pub(crate) fn read_str_dataset(file: &Path, group: &hdf5::Group, name: &str) -> Result<String> {
    group
        .dataset(name)
        .and_then(|d| d.read_scalar::<VarLenUnicode>())
        .map(|s| s.as_str().to_string())
        .map_err(h5err(file, object(group, name)))
}

/// Writes a scalar (shape `()`) dataset.
pub(crate) fn write_scalar_dataset<T: H5Type>(
    file: &Path,
    group: &hdf5::Group,
    name: &str,
    value: &T,
) -> Result<()> {
    (|| -> hdf5::Result<()> {
        let ds = group.new_dataset::<T>().shape(()).create(name)?;
        ds.write_scalar(value)
    })()
    .map_err(h5err(file, object(group, name)))
}

/// Reads a scalar dataset.
pub(crate) fn read_scalar_dataset<T: H5Type>(
    file: &Path,
    group: &hdf5::Group,
    name: &str,
) -> Result<T> {
    group
        .dataset(name)
        .and_then(|d| d.read_scalar::<T>())
        .map_err(h5err(file, object(group, name)))
}

/// Writes a 1-D dataset of any HDF5 type (e.g. `u64` steps).
pub(crate) fn write_vec<T: H5Type>(
    file: &Path,
    group: &hdf5::Group,
    name: &str,
    v: &[T],
) -> Result<()> {
    write_typed(group, name, v, &[v.len()]).map_err(h5err(file, object(group, name)))
}
