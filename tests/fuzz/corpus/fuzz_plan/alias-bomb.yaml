format: thermocell-plan-v1
name: bomb
a: &a ["x","x","x","x","x","x","x","x","x"]
b1: &b1 [*a,*a,*a,*a,*a,*a,*a,*a,*a]
b2: &b2 [*b1,*b1,*b1,*b1,*b1,*b1,*b1,*b1,*b1]
b3: &b3 [*b2,*b2,*b2,*b2,*b2,*b2,*b2,*b2,*b2]
b4: &b4 [*b3,*b3,*b3,*b3,*b3,*b3,*b3,*b3,*b3]
b5: &b5 [*b4,*b4,*b4,*b4,*b4,*b4,*b4,*b4,*b4]
b6: &b6 [*b5,*b5,*b5,*b5,*b5,*b5,*b5,*b5,*b5]
b7: &b7 [*b6,*b6,*b6,*b6,*b6,*b6,*b6,*b6,*b6]
b8: &b8 [*b7,*b7,*b7,*b7,*b7,*b7,*b7,*b7,*b7]
b9: &b9 [*b8,*b8,*b8,*b8,*b8,*b8,*b8,*b8,*b8]
fields: *b9
