//! Discrete element mechanics of bonded circular grains (spec §1, paper Eqs. 1–7).
//!
//! Owns particles, contacts, cohesive bonds and their failure, rigid walls (fixed, moving or
//! servo-controlled), Cundall damping, leapfrog integration and specimen preparation.
