//! The thesis's experiments (Section 4) as protocols over the layers before: build the training and
//! test sets, train, evaluate, and return tables beside the thesis's.

mod table;
mod thesis;

pub use table::Table;
pub use thesis::thesis_table;
