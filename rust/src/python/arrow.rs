//! Arrow tables handed to Python: a table of record batches that polars and
//! pyarrow take zero-copy through the Arrow PyCapsule interface
//! (`__arrow_c_stream__`, an Arrow C stream in a capsule named
//! "arrow_array_stream").
//!
//! A class of our own rather than pyo3-arrow's: that crate builds arrow-cast,
//! arrow-ord and arrow-select, which were 196 s of a fresh release build's
//! 239 s critical path on 2 cores (`cargo build --release --timings`), for
//! the one thing used here, the stream export that arrow-array's `ffi`
//! feature provides.

use std::ffi::CStr;

use arrow_array::ffi_stream::FFI_ArrowArrayStream;
use arrow_array::{RecordBatch, RecordBatchIterator};
use arrow_schema::SchemaRef;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyCapsule;

/// The capsule name the Arrow PyCapsule interface gives a C stream.
const STREAM: &CStr = c"arrow_array_stream";

/// An Arrow table: record batches of one schema.
#[pyclass(frozen, module = "granrs._core", name = "ArrowTable")]
pub struct ArrowTable {
    schema: SchemaRef,
    batches: Vec<RecordBatch>,
}

impl ArrowTable {
    /// The batches as one table; each must have `schema`.
    pub fn try_new(batches: Vec<RecordBatch>, schema: SchemaRef) -> PyResult<ArrowTable> {
        if let Some(b) = batches.iter().find(|b| b.schema() != schema) {
            return Err(PyValueError::new_err(format!(
                "a record batch's schema {:?} is not the table's {:?}",
                b.schema(),
                schema
            )));
        }
        Ok(ArrowTable { schema, batches })
    }
}

#[pymethods]
impl ArrowTable {
    /// The table as an Arrow C stream in a PyCapsule. A consumer that moves
    /// the stream out marks it released; a capsule dropped unread releases
    /// it (`FFI_ArrowArrayStream`'s drop). `requested_schema` (a cast the
    /// consumer would like) is not honoured: the interface lets a producer
    /// give its own schema.
    #[pyo3(signature = (requested_schema = None))]
    fn __arrow_c_stream__<'py>(
        &self,
        py: Python<'py>,
        requested_schema: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyCapsule>> {
        let _ = requested_schema;
        // the arrays are reference counted: the batches are shared, not copied
        let reader = RecordBatchIterator::new(
            self.batches.clone().into_iter().map(Ok),
            self.schema.clone(),
        );
        let stream = FFI_ArrowArrayStream::new(Box::new(reader));
        // the capsule points at the boxed stream, as the interface asks
        PyCapsule::new_with_value(py, stream, STREAM)
    }

    /// Rows over every batch.
    #[getter]
    fn num_rows(&self) -> usize {
        self.batches.iter().map(RecordBatch::num_rows).sum()
    }

    /// The column names, in order.
    #[getter]
    fn column_names(&self) -> Vec<String> {
        self.schema
            .fields()
            .iter()
            .map(|f| f.name().clone())
            .collect()
    }

    fn __len__(&self) -> usize {
        self.num_rows()
    }

    fn __repr__(&self) -> String {
        format!(
            "ArrowTable({} rows, columns {:?})",
            self.num_rows(),
            self.column_names()
        )
    }
}
