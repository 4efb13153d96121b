//! kinetrace
