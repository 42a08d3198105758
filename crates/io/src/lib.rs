//! brickcast-io
