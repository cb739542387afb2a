device: bad
word_order: big
registers:
  - {name: a, table: holding, address: 65535, type: u32, access: rw}
  - {name: a, table: coil, address: 0, type: u16, access: r}
