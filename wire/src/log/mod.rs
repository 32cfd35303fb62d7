//! The MCAP log of DESIGN §5: ROS 2 types and schemas (`ros`), each service's messages as
//! channels and back (`codec`), and the file (`file`: write, read, recover); and a bag someone
//! else recorded, read for its clouds (`bag`) and its transform tree (`tf`); the same types taken
//! from the network (`ros_in`).

pub mod bag;
pub mod cdr_read;
pub mod codec;
pub mod file;
pub mod ros;
pub mod ros_in;
pub mod tf;

pub use codec::{LogMessage, Owned};
pub use file::{is_mcap, parse_log, read_log, recover, Log, LogError, LogWriter, Recovered};

#[cfg(test)]
mod tests;
