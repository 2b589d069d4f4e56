//! Track and reconstruction file formats.
