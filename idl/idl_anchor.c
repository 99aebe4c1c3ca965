/* Anchor: the library consists of the idlc-generated qcar.c. */
