"""The paper's experiments (Sections 4.2-4.4), run offline against the plant of ``sitl_mock``."""
