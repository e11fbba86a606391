//! Controller side of the CAN protocol, generic over `embedded_can` (filled in by issue 2).
