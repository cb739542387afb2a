device: small
word_order: little
registers:
  - {name: a, table: holding, address: 0, type: f32, count: 2, scale: 0.5, unit: mm, access: rw, description: "Codes: 0 = off; 1 = on"}
  - {name: b, table: coil, address: 0, type: bool, count: 3, access: rw}
  - {name: c, table: input, address: 10, type: ascii, count: 4, access: r}
  - {name: d, table: input, address: 14, type: i32, access: r}
