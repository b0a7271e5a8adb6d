//! What shows behind a scene's objects: the colour its images are composited on and its renders
//! are drawn on, or a random colour per training ray.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A scene's background.
///
/// Loaders composite RGBA images on [`Background::rgb`] (`c = a rgb + (1 - a) bg`) and keep
/// each pixel's alpha ([`crate::Split::transparency`]); renderers draw what no sample hides on
/// it; [`Background::Random`] asks a trainer to composite each training ray on a colour of its
/// own.
///
/// Spelled `black`, `white`, `random` or `r,g,b` ([`FromStr`], [`fmt::Display`]); serde writes
/// the names as strings and a colour as `[r, g, b]`, and reads either (`[0, 0, 0]` is
/// `Black`, `[1, 1, 1]` is `White`). Two backgrounds are equal when they are both random or
/// both not and have the same colour (`Colour([0.0; 3]) == Black`).
///
/// ```
/// use scene::Background;
/// assert_eq!(Background::White.rgb(), [1.0; 3]);
/// assert_eq!(Background::Random.rgb(), [0.0; 3]); // kept on black, drawn on black
/// assert_eq!("random".parse::<Background>()?, Background::Random);
/// assert_eq!("1,1,1".parse::<Background>()?, Background::White);
/// assert_eq!(Background::Colour([0.5, 0.25, 1.0]).to_string(), "0.5,0.25,1");
/// assert_eq!(serde_json::to_string(&Background::Black)?, "\"black\"");
/// let b: Background = serde_json::from_str("[0.0, 0.0, 0.0]")?;
/// assert_eq!(b, Background::Black);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub enum Background {
    /// Black: premultiplied alpha, as the course npz stores its images.
    #[default]
    Black,
    /// White (the usual Blender convention).
    White,
    /// A random colour per training ray (instant-ngp and nerfstudio train so): the images are
    /// kept on black with each pixel's alpha, a trainer composites each training ray's target
    /// on its own colour, and validation views and renders are on black.
    Random,
    /// One colour, RGB in `[0, 1]`.
    Colour([f32; 3]),
}

impl Background {
    /// The background of one colour: [`Background::Black`] for `[0, 0, 0]`,
    /// [`Background::White`] for `[1, 1, 1]`, else [`Background::Colour`].
    pub fn from_rgb(rgb: [f32; 3]) -> Self {
        if rgb == [0.0; 3] {
            Background::Black
        } else if rgb == [1.0; 3] {
            Background::White
        } else {
            Background::Colour(rgb)
        }
    }

    /// The colour images are composited on and renders are drawn on, RGB in `[0, 1]`: black
    /// for [`Background::Random`] (whose training colours are drawn per ray).
    pub fn rgb(self) -> [f32; 3] {
        match self {
            Background::Black | Background::Random => [0.0; 3],
            Background::White => [1.0; 3],
            Background::Colour(c) => c,
        }
    }

    /// Whether each training ray gets a random colour.
    pub fn is_random(self) -> bool {
        matches!(self, Background::Random)
    }

    /// [`Background::rgb`] in words: `black`, `white` or `r,g,b` (as in "alpha composited on
    /// black", which [`Background::Random`] also is).
    pub fn colour_name(self) -> String {
        Background::from_rgb(self.rgb()).to_string()
    }
}

impl PartialEq for Background {
    fn eq(&self, other: &Self) -> bool {
        self.is_random() == other.is_random() && self.rgb() == other.rgb()
    }
}

impl fmt::Display for Background {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_random() {
            return f.write_str("random");
        }
        match Background::from_rgb(self.rgb()) {
            Background::Colour([r, g, b]) => write!(f, "{r},{g},{b}"),
            Background::White => f.write_str("white"),
            _ => f.write_str("black"),
        }
    }
}

impl FromStr for Background {
    type Err = String;

    /// `black`, `white`, `random`, or a colour `r,g,b` of three numbers in `[0, 1]`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "black" => return Ok(Background::Black),
            "white" => return Ok(Background::White),
            "random" => return Ok(Background::Random),
            _ => {}
        }
        let bad = || format!("unknown background {s:?}: expected black, white, random or r,g,b");
        let parts: Vec<f32> = s
            .split(',')
            .map(|p| p.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        match parts[..] {
            [r, g, b] if [r, g, b].iter().all(|c| (0.0..=1.0).contains(c)) => {
                Ok(Background::from_rgb([r, g, b]))
            }
            _ => Err(bad()),
        }
    }
}

impl Serialize for Background {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match Background::from_rgb(self.rgb()) {
            Background::Colour(c) if !self.is_random() => c.serialize(s),
            _ => s.serialize_str(&self.to_string()),
        }
    }
}

/// What a serialized background holds: a name or a colour.
#[derive(Deserialize)]
#[serde(untagged)]
enum Written {
    Name(String),
    Rgb([f32; 3]),
}

impl<'de> Deserialize<'de> for Background {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match Written::deserialize(d)? {
            Written::Name(n) => match n.as_str() {
                "black" | "white" | "random" => n.parse().map_err(serde::de::Error::custom),
                _ => Err(serde::de::Error::custom(format!(
                    "unknown background {n:?}: expected black, white, random or [r, g, b]"
                ))),
            },
            Written::Rgb(c) => Ok(Background::from_rgb(c)),
        }
    }
}
