//! Modal analysis: FRFs, modal identification, joint stiffness.
