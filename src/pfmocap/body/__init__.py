"""Body models: the articulated skeleton and (later) the shape of its surface."""
