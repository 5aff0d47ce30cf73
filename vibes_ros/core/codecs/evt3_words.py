"""Wire constants of Prophesee EVT 3.0: 16-bit little-endian words, the type in bits 15..12."""

#: Position of the word type (code) in a word.
CODE_SHIFT = 12

#: Row of the following events: [11] system type, [10:0] y.
ADDR_Y = 0x0
#: One CD event at the current row and time: [11] polarity, [10:0] x.
ADDR_X = 0x2
#: Base column and polarity for the following vector words: [11] polarity, [10:0] x.
VECT_BASE_X = 0x3
#: Twelve-column validity mask [11:0]: an event at base + i per set bit i; base += 12.
VECT_12 = 0x4
#: Eight-column validity mask [7:0]: an event at base + i per set bit i; base += 8.
VECT_8 = 0x5
#: Time bits 11..0 (microseconds).
TIME_LOW = 0x6
#: Continuation payload of an OTHERS word (skipped).
CONTINUED_4 = 0x7
#: Time bits 23..12 (microseconds).
TIME_HIGH = 0x8
#: External trigger: [11:8] channel id, [0] edge (1 rising).
EXT_TRIGGER = 0xA
#: Monitoring and system words (skipped).
OTHERS = 0xE
#: Continuation payload of an OTHERS word (skipped).
CONTINUED_12 = 0xF

#: Bits of x and y in an address word: sensors up to 2048 pixels wide or tall.
ADDRESS_BITS = 11
ADDRESS_LIMIT = 1 << ADDRESS_BITS
#: Bits of one time word; TIME_HIGH and TIME_LOW together hold a 24-bit microsecond clock.
TIME_WORD_BITS = 12
TIME_WORD_MASK = (1 << TIME_WORD_BITS) - 1
CLOCK_BITS = 2 * TIME_WORD_BITS
#: A TIME_HIGH this far or less below the last one is jitter, not a wrap of the 24-bit clock.
WRAP_TOLERANCE = 10
#: Columns covered by VECT_12 and VECT_8 words.
VECT_12_WIDTH = 12
VECT_8_WIDTH = 8
