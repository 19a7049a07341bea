//! Placeholder crate: the layout of design.md §6 is fixed now, its content lands with a later
//! issue (see the crate description). It holds no code yet on purpose.
