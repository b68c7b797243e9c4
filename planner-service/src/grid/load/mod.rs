//! Map loaders: the contract's JSON Map, Moving AI `.map`, ROS map_server `.yaml` + `.pgm`.
