//! A training centre: many cabs, one instructor, over Zenoh.
//!
//! Every cab's station is put on Zenoh by [`publish`] under the keys of [`keys`]; the
//! centre ([`cabs`] for what it hears, [`server`] for its pages) subscribes to
//! `crane/*/…`, shows one tile per cab and serves each cab's full station at `/cab/<cab>/`
//! ([`remote`]), its commands sent as queries to that cab alone. [`session`] opens a Zenoh
//! session from the command line's options.

pub mod cabs;
pub mod hub;
pub mod keys;
pub mod publish;
pub mod remote;
pub mod server;
pub mod session;

pub use hub::Centre;
