//! Small-signal analysis (placeholder, filled below).
