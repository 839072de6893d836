//! The simulated board on TCP in real time (`serra sim`): in progress.
